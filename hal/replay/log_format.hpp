#pragma once
// The recorder's log format: the pure codec shared by the writer (firmware/recorder) and the
// reader (hal/replay). No I/O here: bytes in, records out.
//
// A log is a directory:
//   DIR/records.bin               append-only records, below
//   DIR/calib.yaml                the camera calibration (write_calibration), for other tools
//   DIR/frames/NNNNNN_left.png    the stereo pair of frame record index NNNNNN (8-bit BGR)
//   DIR/frames/NNNNNN_right.png
//
// records.bin is a sequence of records, all integers little-endian, floats IEEE-754:
//   offset 0   u32 magic          0x4352464E ("NFRC" in file order)
//          4   u16 type           RecordType below
//          6   u16 version        of that type's payload layout (1 for all types today)
//          8   u32 payload_len    bytes of payload (<= kMaxPayload)
//         12   payload
//   12+len     u32 crc32          CRC-32 (IEEE 802.3, as zlib) of the 12 header bytes + payload
//
// Payloads (version 1):
//   header   u32 format_version (kFormatVersion), i64 start_ns (recording clock when recording
//            began; the replay clock starts there), calibration: i32 width, i32 height,
//            f64 fx fy cx cy baseline_m mount_x_m mount_y_m camera_height_m camera_pitch_deg,
//            scanner mount f64 x y z yaw, drive limits f64 track_m max_speed_mps
//            max_accel_mps2, u32 n + n bytes description (world, robot, seed: free text)
// Every stream record then starts with i64 recorded_ns: the recording clock when the loop
// handed the value to the recorder, i.e. when the firmware had it. Replay delivers a record
// at its recorded_ns, not at its measurement stamp: a scan is stamped at its first beam, a
// revolution before it arrives, and handing it over at that stamp would give the replayed
// loop data earlier than the robot had it.
//   frame    i64 recorded_ns, u64 seq, i64 left_stamp_ns, i64 right_stamp_ns,
//            u64 index (of the PNG pair)
//   scan     i64 recorded_ns, i64 stamp_ns, i64 time_increment_ns, f32 angle_min
//            angle_increment range_min range_max, i32 count, u64 seq, f32 ranges[count]
//   odometry i64 recorded_ns, i64 stamp_ns, f64 left_m right_m left_mps right_mps, u64 seq
//   pose     i64 recorded_ns, i64 stamp_ns, f64 x y yaw sigma_xy_m sigma_yaw_rad, u64 seq
//   bumper   i64 recorded_ns, i64 stamp_ns, u8 pressed, u64 presses, u64 seq
//   command  i64 recorded_ns, i64 stamp_ns, f64 left_mps right_mps
//   drops    u64 per stream, cumulative, in Stream order: records the recorder had to drop
//            because its ring was full (the latest drops record holds the totals)
//   end      empty: the recorder stopped cleanly; a log without one was cut short
// The first record is always the header. Readers skip record types they do not know (their
// CRC still checked), so types can be added without a format version bump; changing a known
// payload bumps that type's version.
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "hal/bumper.hpp"
#include "hal/drive_base.hpp"
#include "hal/pose_source.hpp"
#include "hal/range_scanner.hpp"
#include "nav/core/calibration.hpp"

namespace nearfar::replay {

inline constexpr std::uint32_t kMagic = 0x4352464E;
inline constexpr std::uint32_t kFormatVersion = 1;
inline constexpr std::uint16_t kPayloadVersion = 1;
inline constexpr std::size_t kRecordHeaderBytes = 12, kCrcBytes = 4;
inline constexpr std::uint32_t kMaxPayload = 1u << 20;

enum class RecordType : std::uint16_t {
  header = 1,
  frame = 2,
  scan = 3,
  odometry = 4,
  pose = 5,
  bumper = 6,
  command = 7,
  drops = 8,
  end = 9,
};
const char* to_string(RecordType t);  // "scan", ...; "unknown" for other values

// The recorded streams, in the order of DropCounts.
enum Stream : int { kFrames = 0, kScans, kOdometry, kPoses, kBumper, kCommands, kStreamCount };

struct LogHeader {
  std::uint32_t format_version = kFormatVersion;
  std::int64_t start_ns = 0;
  StereoCalibration calibration;
  hal::ScannerMount scanner_mount;
  hal::DriveLimits drive_limits;
  std::string description;
};

struct FrameRecord {
  std::uint64_t seq = 0;
  std::int64_t left_stamp_ns = 0, right_stamp_ns = 0;
  std::uint64_t index = 0;
};

using DropCounts = std::array<std::uint64_t, kStreamCount>;

// CRC-32/ISO-HDLC (zlib's crc32): crc32("123456789") == 0xCBF43926. `crc` chains calls.
std::uint32_t crc32(const std::uint8_t* data, std::size_t size, std::uint32_t crc = 0);

// Append one complete record (header, payload, CRC) to `out`.
void append_record(std::vector<std::uint8_t>& out, const LogHeader& h);
void append_record(std::vector<std::uint8_t>& out, std::int64_t recorded_ns, const FrameRecord& f);
void append_record(std::vector<std::uint8_t>& out, std::int64_t recorded_ns,
                   const hal::RangeScan& s);
void append_record(std::vector<std::uint8_t>& out, std::int64_t recorded_ns,
                   const hal::WheelOdometry& o);
void append_record(std::vector<std::uint8_t>& out, std::int64_t recorded_ns,
                   const hal::PoseEstimate& p);
void append_record(std::vector<std::uint8_t>& out, std::int64_t recorded_ns,
                   const hal::BumperState& b);
void append_record(std::vector<std::uint8_t>& out, std::int64_t recorded_ns,
                   const hal::WheelCommand& c);
void append_record(std::vector<std::uint8_t>& out, const DropCounts& d);
void append_end_record(std::vector<std::uint8_t>& out);

// One record found in a buffer; payload points into that buffer.
struct RecordView {
  RecordType type{};
  std::uint16_t version = 0;
  const std::uint8_t* payload = nullptr;
  std::uint32_t size = 0;
  std::size_t offset = 0;  // of the record's first byte
  std::size_t bytes = 0;   // whole record, header to CRC
};

enum class Scan { ok, end, truncated, corrupt };

// Reads the record at data[offset]: ok (out filled), end (offset == size), truncated (the
// buffer ends inside the record) or corrupt (bad magic, absurd length, bad CRC). `problem`
// says what, for the last two, e.g. "partial scan record (2000 of 5820 bytes)".
Scan next_record(const std::uint8_t* data, std::size_t size, std::size_t offset, RecordView& out,
                 std::string& problem);

// Payload decoders: false if the payload does not have the layout its type and version say.
// For stream records, record_stamp() gives recorded_ns.
bool decode(const RecordView& r, LogHeader& out);
bool decode(const RecordView& r, FrameRecord& out);
bool decode(const RecordView& r, hal::RangeScan& out);
bool decode(const RecordView& r, hal::WheelOdometry& out);
bool decode(const RecordView& r, hal::PoseEstimate& out);
bool decode(const RecordView& r, hal::BumperState& out);
bool decode(const RecordView& r, hal::WheelCommand& out);
bool decode(const RecordView& r, DropCounts& out);

// "frames/000012_left.png": where frame record `index`'s image lives, relative to the log.
std::string frame_file(std::uint64_t index, bool left);

// A stream record's recorded_ns: when it is replayed. 0 for the header, drops, end.
std::int64_t record_stamp(const RecordView& r);

}  // namespace nearfar::replay
