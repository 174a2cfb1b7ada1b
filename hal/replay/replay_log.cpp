#include "hal/replay/replay_log.hpp"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <stdexcept>

namespace nearfar::replay {
namespace {

std::uint32_t be32(const unsigned char* b) {
  return static_cast<std::uint32_t>(b[0]) << 24 | static_cast<std::uint32_t>(b[1]) << 16 |
         static_cast<std::uint32_t>(b[2]) << 8 | static_cast<std::uint32_t>(b[3]);
}

std::vector<std::uint8_t> read_all(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open for reading");
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  in.seekg(0);
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(size > 0 ? size : 0));
  if (!bytes.empty() && !in.read(reinterpret_cast<char*>(bytes.data()), size))
    throw std::runtime_error(path + ": read error");
  return bytes;
}

void check_calibration(const std::string& path, const StereoCalibration& c) {
  if (c.width <= 0 || c.height <= 0 || c.width > 16384 || c.height > 16384 || !(c.fx > 0) ||
      !(c.fy > 0) || !(c.baseline_m > 0))
    throw std::runtime_error(path + ": header record: implausible calibration (" +
                             std::to_string(c.width) + "x" + std::to_string(c.height) + ")");
}

LogHeader read_header(const std::string& path, const std::vector<std::uint8_t>& bytes,
                      RecordView& r) {
  std::string problem;
  const Scan s = next_record(bytes.data(), bytes.size(), 0, r, problem);
  if (s == Scan::end) throw std::runtime_error(path + ": empty: not a nearfar log");
  if (s == Scan::corrupt)
    throw std::runtime_error(path + ": not a nearfar log (" + problem + " at byte 0)");
  if (s == Scan::truncated)
    throw std::runtime_error(path + ": cut inside the header record (" + problem +
                             "): nothing to replay");
  if (r.type != RecordType::header)
    throw std::runtime_error(path + ": not a nearfar log (first record is a " + to_string(r.type) +
                             " record, not the header)");
  if (r.version != kPayloadVersion)
    throw std::runtime_error(path + ": header record layout version " + std::to_string(r.version) +
                             " is not supported (this build reads " +
                             std::to_string(kPayloadVersion) + ")");
  LogHeader h;
  // The format version leads the payload: read it first so that a newer log is reported as
  // such rather than as a malformed header.
  if (r.size >= 4)
    h.format_version =
        static_cast<std::uint32_t>(r.payload[0] | r.payload[1] << 8 | r.payload[2] << 16 |
                                   static_cast<std::uint32_t>(r.payload[3]) << 24);
  if (h.format_version != kFormatVersion)
    throw std::runtime_error(path + ": log format version " + std::to_string(h.format_version) +
                             " is not supported (this build reads version " +
                             std::to_string(kFormatVersion) + ")");
  if (!decode(r, h)) throw std::runtime_error(path + ": malformed header record");
  check_calibration(path, h.calibration);
  return h;
}

int stream_of(RecordType t) {
  switch (t) {
    case RecordType::frame:
      return kFrames;
    case RecordType::scan:
      return kScans;
    case RecordType::odometry:
      return kOdometry;
    case RecordType::pose:
      return kPoses;
    case RecordType::bumper:
      return kBumper;
    case RecordType::command:
      return kCommands;
    default:
      return -1;
  }
}

// Checks that a stamped record decodes (a CRC-valid record with a payload of the wrong
// layout, e.g. a newer version of its type, cannot be replayed) and that a frame's images are
// whole. Returns the reason it cannot be replayed, or "" if it can.
std::string unreplayable(const LoadedLog& log, const RecordView& r) {
  bool ok = false;
  switch (r.type) {
    case RecordType::frame: {
      FrameRecord f;
      if (!decode(r, f)) break;
      for (bool left : {true, false}) {
        const std::string file = frame_file(f.index, left);
        if (!whole_png(log.dir + "/" + file, log.header.calibration.width,
                       log.header.calibration.height))
          return "frame record names " + file + ", which is missing or incomplete";
      }
      return "";
    }
    case RecordType::scan: {
      hal::RangeScan s;
      ok = decode(r, s);
      break;
    }
    case RecordType::odometry: {
      hal::WheelOdometry o;
      ok = decode(r, o);
      break;
    }
    case RecordType::pose: {
      hal::PoseEstimate p;
      ok = decode(r, p);
      break;
    }
    case RecordType::bumper: {
      hal::BumperState b;
      ok = decode(r, b);
      break;
    }
    case RecordType::command: {
      hal::WheelCommand c;
      ok = decode(r, c);
      break;
    }
    default:
      ok = true;
  }
  if (ok) return "";
  return std::string(to_string(r.type)) + " record of layout version " + std::to_string(r.version) +
         " that this build cannot decode";
}

}  // namespace

bool whole_png(const std::string& path, int width, int height) {
  static const unsigned char kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  static const unsigned char kIend[12] = {0, 0, 0, 0, 'I', 'E', 'N', 'D', 0xAE, 0x42, 0x60, 0x82};
  std::ifstream in(path, std::ios::binary);
  if (!in) return false;
  unsigned char head[24], tail[12];
  if (!in.read(reinterpret_cast<char*>(head), sizeof head)) return false;
  in.seekg(-static_cast<std::streamoff>(sizeof tail), std::ios::end);
  if (!in.read(reinterpret_cast<char*>(tail), sizeof tail)) return false;
  return std::equal(kSignature, kSignature + 8, head) && std::equal(kIend, kIend + 12, tail) &&
         be32(head + 8) == 13 && std::equal(head + 12, head + 16, "IHDR") &&
         be32(head + 16) == static_cast<std::uint32_t>(width) &&
         be32(head + 20) == static_cast<std::uint32_t>(height);
}

LoadedLog load_log(const std::string& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    throw std::runtime_error(dir + ": not a directory (expected a nearfar log directory)");
  const std::string path = dir + "/records.bin";
  if (!fs::is_regular_file(path, ec))
    throw std::runtime_error(dir + ": not a nearfar log (no records.bin)");
  LoadedLog log;
  log.dir = dir;
  log.bytes = read_all(path);
  RecordView r;
  log.header = read_header(path, log.bytes, r);
  log.last_stamp_ns = log.header.start_ns;

  std::size_t offset = r.bytes, records = 1;
  bool clean = false;
  std::string why;  // why the replay stops before the end of the file
  for (;;) {
    std::string problem;
    const Scan s = next_record(log.bytes.data(), log.bytes.size(), offset, r, problem);
    if (s == Scan::end) break;
    if (s == Scan::truncated) {
      why = "truncated at byte " + std::to_string(offset) + " (" + problem + ")";
      break;
    }
    if (s == Scan::corrupt) {
      why = "corrupt at byte " + std::to_string(offset) + " (" + problem + ")";
      break;
    }
    if (r.type == RecordType::header) {
      why = "corrupt at byte " + std::to_string(offset) + " (a second header record)";
      break;
    }
    if (const std::string bad = unreplayable(log, r); !bad.empty()) {
      why = "stops at byte " + std::to_string(offset) + " (" + bad + ")";
      break;
    }
    ++records;
    offset += r.bytes;
    if (const int st = stream_of(r.type); st >= 0) {
      const std::int64_t stamp = record_stamp(r);
      log.streams[static_cast<std::size_t>(st)].push_back({stamp, r});
      log.last_stamp_ns = std::max(log.last_stamp_ns, stamp);
    } else if (r.type == RecordType::drops) {
      DropCounts d{};
      if (decode(r, d)) {
        log.info.recorder_drops = 0;
        for (std::uint64_t x : d) log.info.recorder_drops += x;
      }
    } else if (r.type == RecordType::end) {
      clean = true;
      break;
    }
  }
  log.info.records = records;
  log.info.truncated = !clean;
  const std::string replaying = "replaying " + std::to_string(records) + " whole records";
  if (clean) {
    log.info.detail = path + ": " + std::to_string(records) + " records, ended cleanly";
    if (offset < log.bytes.size())
      log.info.detail +=
          "; " + std::to_string(log.bytes.size() - offset) + " bytes after the end record ignored";
  } else if (why.empty()) {
    log.info.detail = path + ": ends at byte " + std::to_string(offset) +
                      " without the recorder's end record (the recording was cut short); " +
                      replaying;
  } else {
    log.info.detail = path + ": " + why + "; " + replaying;
  }
  // What is not replayed is not kept: the records point into the prefix that stays.
  log.bytes.resize(offset);
  return log;
}

}  // namespace nearfar::replay
