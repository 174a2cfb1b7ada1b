#pragma once
// Reading a log directory into memory and indexing its records per stream. Internal to
// hal/replay.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "hal/replay/log_format.hpp"
#include "hal/replay/replay_robot.hpp"

namespace nearfar::replay {

struct StampedRecord {
  std::int64_t stamp_ns = 0;
  RecordView view;  // points into LoadedLog::bytes
};

struct LoadedLog {
  std::string dir;
  std::vector<std::uint8_t> bytes;  // records.bin up to the end of the last whole record
  LogHeader header;
  std::array<std::vector<StampedRecord>, kStreamCount> streams;  // each in file order
  ReplayInfo info;
  std::int64_t last_stamp_ns = 0;
};

// Throws std::runtime_error naming the path when `dir` is not a log (see open_replay).
LoadedLog load_log(const std::string& dir);

// True if `path` is a whole PNG (signature, IHDR of the given size, IEND at the end): what the
// recorder renames into place. A half-written or missing image fails.
bool whole_png(const std::string& path, int width, int height);

}  // namespace nearfar::replay
