#pragma once
// A recorded log (firmware/recorder.hpp; format in hal/replay/log_format.hpp) played back
// through the HAL: the same five devices as the robot, and a lockstep clock, so that the same
// loop code runs unchanged on a recording and must compute the same commands.
//
// Time: the replay clock runs on the recording clock's timeline, starting at the header's
// start_ns, and advances only when the firmware sleeps or charges compute (rounded up to the
// quantum given at open, as the simulator does). Each record carries recorded_ns, the time the
// recorded firmware had the value; after any clock call, every record with recorded_ns <=
// now_ns() has been delivered to its device's latest-value slot, in file order. read_latest()
// then behaves as on the robot (newest value, true once per new value, only while active), so
// a loop that runs on the same timeline sees exactly what the recorded loop saw.
//
// A log cut short (power loss, full disk) or damaged replays up to its last whole record, and
// info() says where and why it stops. Opening something that is not a log at all throws.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "hal/bumper.hpp"
#include "hal/clock.hpp"
#include "hal/drive_base.hpp"
#include "hal/pose_source.hpp"
#include "hal/range_scanner.hpp"
#include "hal/replay/log_format.hpp"
#include "hal/stereo_camera.hpp"

namespace nearfar::replay {

struct ReplayInfo {
  std::size_t records = 0;  // whole records that replay (header, drops and end included)
  // The log does not end with the recorder's end record: it was cut (crash, power loss),
  // truncated mid-record, or damaged (bad CRC, missing image); `detail` says which, and where.
  bool truncated = false;
  // e.g. "LOG/records.bin: truncated at byte 123456 (partial scan record (2000 of 5820
  // bytes)); replaying 812 whole records"
  std::string detail;
  std::uint64_t recorder_drops = 0;  // records the recorder dropped (its rings were full)
};

class ReplayRobot {
 public:
  virtual ~ReplayRobot() = default;
  virtual hal::Clock& clock() = 0;
  virtual hal::StereoCamera& camera() = 0;  // calibration(): the logged one
  virtual hal::RangeScanner& laser() = 0;
  // read_latest(): the logged odometry. command() drives nothing: accepted commands are
  // kept in commanded(), for comparison with recorded_commands().
  virtual hal::DriveBase& drive() = 0;
  virtual hal::PoseSource& pose() = 0;
  virtual hal::Bumper& bumper() = 0;

  virtual const ReplayInfo& info() const = 0;
  virtual const LogHeader& header() const = 0;
  // Every record has been delivered (the clock has passed the last stamp).
  virtual bool finished() const = 0;
  // The largest recorded_ns among the whole records (header start_ns if there is none).
  virtual std::int64_t last_stamp_ns() const = 0;
  // The commands the recorded firmware computed, in file order.
  virtual std::vector<hal::WheelCommand> recorded_commands() const = 0;
  // The commands the replayed firmware sent to drive().command() while it was active.
  virtual const std::vector<hal::WheelCommand>& commanded() const = 0;
};

// Reads DIR/records.bin (and checks DIR/frames/ for the images its frame records name).
// Throws std::runtime_error naming the path and the problem when DIR is not a log, its header
// record is missing or damaged, or its format version is not one this build reads; and
// std::invalid_argument for a compute quantum <= 0. Images are checked to be whole PNGs at
// open and decoded on delivery; one damaged inside (not cut) makes the clock call that would
// deliver it throw std::runtime_error naming the file.
std::unique_ptr<ReplayRobot> open_replay(const std::string& dir, double compute_quantum_s = 0.01);

}  // namespace nearfar::replay
