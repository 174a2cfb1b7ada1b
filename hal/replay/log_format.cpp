#include "hal/replay/log_format.hpp"

#include <cstdio>
#include <cstring>

#include "hal/replay/byte_io.hpp"

namespace nearfar::replay {
namespace {

constexpr std::array<std::uint32_t, 256> make_crc_table() {
  std::array<std::uint32_t, 256> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    t[i] = c;
  }
  return t;
}
constexpr std::array<std::uint32_t, 256> kCrcTable = make_crc_table();

using bytes::In;
using bytes::Out;
using bytes::read_u16;
using bytes::read_u32;

// Writes the record header with a placeholder length, runs `payload`, then patches the length
// and appends the CRC.
template <class F>
void framed(std::vector<std::uint8_t>& v, RecordType type, F&& payload) {
  const std::size_t start = v.size();
  Out o(v);
  o.u32(kMagic);
  o.u16(static_cast<std::uint16_t>(type));
  o.u16(kPayloadVersion);
  o.u32(0);
  payload(o);
  const auto len = static_cast<std::uint32_t>(v.size() - start - kRecordHeaderBytes);
  for (int i = 0; i < 4; ++i) v[start + 8 + i] = static_cast<std::uint8_t>(len >> (8 * i));
  o.u32(crc32(v.data() + start, v.size() - start));
}

bool is(const RecordView& r, RecordType t) {
  return r.type == t && r.version == kPayloadVersion;
}

}  // namespace

const char* to_string(RecordType t) {
  switch (t) {
    case RecordType::header:
      return "header";
    case RecordType::frame:
      return "frame";
    case RecordType::scan:
      return "scan";
    case RecordType::odometry:
      return "odometry";
    case RecordType::pose:
      return "pose";
    case RecordType::bumper:
      return "bumper";
    case RecordType::command:
      return "command";
    case RecordType::drops:
      return "drops";
    case RecordType::end:
      return "end";
  }
  return "unknown";
}

std::uint32_t crc32(const std::uint8_t* data, std::size_t size, std::uint32_t crc) {
  crc = ~crc;
  for (std::size_t i = 0; i < size; ++i) crc = kCrcTable[(crc ^ data[i]) & 0xFFu] ^ (crc >> 8);
  return ~crc;
}

void append_record(std::vector<std::uint8_t>& out, const LogHeader& h) {
  framed(out, RecordType::header, [&](Out& o) {
    o.u32(h.format_version);
    o.i64(h.start_ns);
    const StereoCalibration& c = h.calibration;
    o.i32(c.width);
    o.i32(c.height);
    for (double x : {c.fx, c.fy, c.cx, c.cy, c.baseline_m, c.mount_x_m, c.mount_y_m,
                     c.camera_height_m, c.camera_pitch_deg})
      o.f64(x);
    for (double x : {h.scanner_mount.x, h.scanner_mount.y, h.scanner_mount.z, h.scanner_mount.yaw})
      o.f64(x);
    for (double x :
         {h.drive_limits.track_m, h.drive_limits.max_speed_mps, h.drive_limits.max_accel_mps2})
      o.f64(x);
    // Bounded so that the header always fits kMaxPayload.
    const std::size_t n = h.description.size() < 65536 ? h.description.size() : 65536;
    o.u32(static_cast<std::uint32_t>(n));
    o.bytes(h.description.data(), n);
  });
}

void append_record(std::vector<std::uint8_t>& out, std::int64_t recorded_ns, const FrameRecord& f) {
  framed(out, RecordType::frame, [&](Out& o) {
    o.i64(recorded_ns);
    o.u64(f.seq);
    o.i64(f.left_stamp_ns);
    o.i64(f.right_stamp_ns);
    o.u64(f.index);
  });
}

void append_record(std::vector<std::uint8_t>& out, std::int64_t recorded_ns,
                   const hal::RangeScan& s) {
  framed(out, RecordType::scan, [&](Out& o) {
    o.i64(recorded_ns);
    const int count = s.count < 0 ? 0 : (s.count > s.kMaxBeams ? s.kMaxBeams : s.count);
    o.i64(s.stamp_ns);
    o.i64(s.time_increment_ns);
    o.f32(s.angle_min);
    o.f32(s.angle_increment);
    o.f32(s.range_min);
    o.f32(s.range_max);
    o.i32(count);
    o.u64(s.seq);
    for (int i = 0; i < count; ++i) o.f32(s.ranges[static_cast<std::size_t>(i)]);
  });
}

void append_record(std::vector<std::uint8_t>& out, std::int64_t recorded_ns,
                   const hal::WheelOdometry& w) {
  framed(out, RecordType::odometry, [&](Out& o) {
    o.i64(recorded_ns);
    o.i64(w.stamp_ns);
    for (double x : {w.left_m, w.right_m, w.left_mps, w.right_mps}) o.f64(x);
    o.u64(w.seq);
  });
}

void append_record(std::vector<std::uint8_t>& out, std::int64_t recorded_ns,
                   const hal::PoseEstimate& p) {
  framed(out, RecordType::pose, [&](Out& o) {
    o.i64(recorded_ns);
    o.i64(p.stamp_ns);
    for (double x : {p.pose.x, p.pose.y, p.pose.yaw, p.sigma_xy_m, p.sigma_yaw_rad}) o.f64(x);
    o.u64(p.seq);
  });
}

void append_record(std::vector<std::uint8_t>& out, std::int64_t recorded_ns,
                   const hal::BumperState& b) {
  framed(out, RecordType::bumper, [&](Out& o) {
    o.i64(recorded_ns);
    o.i64(b.stamp_ns);
    o.u8(b.pressed ? 1 : 0);
    o.u64(b.presses);
    o.u64(b.seq);
  });
}

void append_record(std::vector<std::uint8_t>& out, std::int64_t recorded_ns,
                   const hal::WheelCommand& c) {
  framed(out, RecordType::command, [&](Out& o) {
    o.i64(recorded_ns);
    o.i64(c.stamp_ns);
    o.f64(c.left_mps);
    o.f64(c.right_mps);
  });
}

void append_record(std::vector<std::uint8_t>& out, const DropCounts& d) {
  framed(out, RecordType::drops, [&](Out& o) {
    for (std::uint64_t x : d) o.u64(x);
  });
}

void append_end_record(std::vector<std::uint8_t>& out) {
  framed(out, RecordType::end, [](Out&) {});
}

Scan next_record(const std::uint8_t* data, std::size_t size, std::size_t offset, RecordView& out,
                 std::string& problem) {
  if (offset >= size) return Scan::end;
  const std::size_t left = size - offset;
  const std::uint8_t* b = data + offset;
  // Judge the magic on what is there, so that a cut inside it is not mistaken for garbage.
  std::uint8_t magic[4];
  for (int i = 0; i < 4; ++i) magic[i] = static_cast<std::uint8_t>(kMagic >> (8 * i));
  if (std::memcmp(b, magic, left < 4 ? left : 4) != 0) {
    problem = "bad magic (not the start of a record)";
    return Scan::corrupt;
  }
  if (left < kRecordHeaderBytes) {
    problem = "partial record header (" + std::to_string(left) + " of 12 bytes)";
    return Scan::truncated;
  }
  const auto type = static_cast<RecordType>(read_u16(b + 4));
  const std::uint32_t len = read_u32(b + 8);
  if (len > kMaxPayload) {
    problem = std::string("absurd payload length ") + std::to_string(len) + " in a " +
              to_string(type) + " record header";
    return Scan::corrupt;
  }
  const std::size_t whole = kRecordHeaderBytes + len + kCrcBytes;
  if (left < whole) {
    problem = std::string("partial ") + to_string(type) + " record (" + std::to_string(left) +
              " of " + std::to_string(whole) + " bytes)";
    return Scan::truncated;
  }
  if (crc32(b, kRecordHeaderBytes + len) != read_u32(b + kRecordHeaderBytes + len)) {
    problem = std::string("bad CRC in a ") + to_string(type) + " record";
    return Scan::corrupt;
  }
  out.type = type;
  out.version = read_u16(b + 6);
  out.payload = b + kRecordHeaderBytes;
  out.size = len;
  out.offset = offset;
  out.bytes = whole;
  return Scan::ok;
}

bool decode(const RecordView& r, LogHeader& h) {
  if (!is(r, RecordType::header)) return false;
  In in(r.payload, r.size);
  h.format_version = in.u32();
  h.start_ns = in.i64();
  StereoCalibration& c = h.calibration;
  c.width = in.i32();
  c.height = in.i32();
  for (double* x : {&c.fx, &c.fy, &c.cx, &c.cy, &c.baseline_m, &c.mount_x_m, &c.mount_y_m,
                    &c.camera_height_m, &c.camera_pitch_deg})
    *x = in.f64();
  for (double* x :
       {&h.scanner_mount.x, &h.scanner_mount.y, &h.scanner_mount.z, &h.scanner_mount.yaw})
    *x = in.f64();
  for (double* x :
       {&h.drive_limits.track_m, &h.drive_limits.max_speed_mps, &h.drive_limits.max_accel_mps2})
    *x = in.f64();
  const std::uint32_t n = in.u32();
  const std::uint8_t* text = in.take(n);
  if (!text) return false;
  h.description.assign(reinterpret_cast<const char*>(text), n);
  return in.done();
}

bool decode(const RecordView& r, FrameRecord& f) {
  if (!is(r, RecordType::frame)) return false;
  In in(r.payload, r.size);
  in.i64();  // recorded_ns: see record_stamp()
  f.seq = in.u64();
  f.left_stamp_ns = in.i64();
  f.right_stamp_ns = in.i64();
  f.index = in.u64();
  return in.done();
}

bool decode(const RecordView& r, hal::RangeScan& s) {
  if (!is(r, RecordType::scan)) return false;
  In in(r.payload, r.size);
  in.i64();  // recorded_ns: see record_stamp()
  s.stamp_ns = in.i64();
  s.time_increment_ns = in.i64();
  s.angle_min = in.f32();
  s.angle_increment = in.f32();
  s.range_min = in.f32();
  s.range_max = in.f32();
  const std::int32_t count = in.i32();
  s.seq = in.u64();
  if (!in.ok() || count < 0 || count > s.kMaxBeams) return false;
  s.count = count;
  for (int i = 0; i < count; ++i) s.ranges[static_cast<std::size_t>(i)] = in.f32();
  return in.done();
}

bool decode(const RecordView& r, hal::WheelOdometry& w) {
  if (!is(r, RecordType::odometry)) return false;
  In in(r.payload, r.size);
  in.i64();  // recorded_ns: see record_stamp()
  w.stamp_ns = in.i64();
  for (double* x : {&w.left_m, &w.right_m, &w.left_mps, &w.right_mps}) *x = in.f64();
  w.seq = in.u64();
  return in.done();
}

bool decode(const RecordView& r, hal::PoseEstimate& p) {
  if (!is(r, RecordType::pose)) return false;
  In in(r.payload, r.size);
  in.i64();  // recorded_ns: see record_stamp()
  p.stamp_ns = in.i64();
  for (double* x : {&p.pose.x, &p.pose.y, &p.pose.yaw, &p.sigma_xy_m, &p.sigma_yaw_rad})
    *x = in.f64();
  p.seq = in.u64();
  return in.done();
}

bool decode(const RecordView& r, hal::BumperState& b) {
  if (!is(r, RecordType::bumper)) return false;
  In in(r.payload, r.size);
  in.i64();  // recorded_ns: see record_stamp()
  b.stamp_ns = in.i64();
  const std::uint8_t pressed = in.u8();
  b.pressed = pressed != 0;
  b.presses = in.u64();
  b.seq = in.u64();
  return in.done() && pressed <= 1;
}

bool decode(const RecordView& r, hal::WheelCommand& c) {
  if (!is(r, RecordType::command)) return false;
  In in(r.payload, r.size);
  in.i64();  // recorded_ns: see record_stamp()
  c.stamp_ns = in.i64();
  c.left_mps = in.f64();
  c.right_mps = in.f64();
  return in.done();
}

bool decode(const RecordView& r, DropCounts& d) {
  if (!is(r, RecordType::drops)) return false;
  In in(r.payload, r.size);
  for (std::uint64_t& x : d) x = in.u64();
  return in.done();
}

std::string frame_file(std::uint64_t index, bool left) {
  char name[64];
  std::snprintf(name, sizeof name, "frames/%06llu_%s.png", static_cast<unsigned long long>(index),
                left ? "left" : "right");
  return name;
}

std::int64_t record_stamp(const RecordView& r) {
  switch (r.type) {
    case RecordType::frame:
    case RecordType::scan:
    case RecordType::odometry:
    case RecordType::pose:
    case RecordType::bumper:
    case RecordType::command: {
      In in(r.payload, r.size);
      return in.i64();
    }
    default:
      return 0;
  }
}

}  // namespace nearfar::replay
