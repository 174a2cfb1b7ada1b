#include "hal/replay/replay_robot.hpp"

#include <cmath>
#include <stdexcept>
#include <string_view>

#include <opencv2/imgcodecs.hpp>

#include "hal/replay/replay_log.hpp"

namespace nearfar::replay {
namespace {

// The lifecycle without hardware behind it: a replayed device never faults.
class ReplayDevice {
 public:
  explicit ReplayDevice(std::string_view name) : name_(name) {}

 protected:
  bool do_configure() {
    if (health_ == hal::Health::unconfigured) health_ = hal::Health::inactive;
    return true;
  }
  bool do_activate() {
    health_ = hal::Health::active;
    return true;
  }
  void do_deactivate() {
    if (health_ == hal::Health::active) health_ = hal::Health::inactive;
  }
  hal::DeviceStatus make_status() const {
    hal::DeviceStatus s;
    s.health = health_;
    s.set_detail("replayed from a log");
    return s;
  }
  bool active() const { return health_ == hal::Health::active; }

  std::string_view name_;
  hal::Health health_ = hal::Health::unconfigured;
};

#define NEARFAR_REPLAY_LIFECYCLE              \
  std::string_view name() const override {    \
    return name_;                             \
  }                                           \
  bool configure() override {                 \
    return do_configure();                    \
  }                                           \
  bool activate() override {                  \
    return do_activate();                     \
  }                                           \
  void deactivate() override {                \
    do_deactivate();                          \
  }                                           \
  bool recover() override {                   \
    return true;                              \
  }                                           \
  hal::DeviceStatus status() const override { \
    return make_status();                     \
  }

// One device's latest-value slot: the clock fills it, read_latest() takes it once.
template <class T>
struct Latest {
  T value{};
  bool fresh = false;
  bool take(bool active, T& out) {
    if (!active || !fresh) return false;
    out = value;
    fresh = false;
    return true;
  }
};

class ReplayCamera final : public hal::StereoCamera, ReplayDevice {
 public:
  explicit ReplayCamera(const StereoCalibration& c) : ReplayDevice("camera"), calib_(c) {
    frame_.left.create(c.height, c.width, CV_8UC3);
    frame_.right.create(c.height, c.width, CV_8UC3);
  }
  NEARFAR_REPLAY_LIFECYCLE
  const StereoCalibration& calibration() const override { return calib_; }
  bool read_latest(hal::StereoFrame& out) override {
    if (!active() || !fresh_) return false;
    frame_.left.copyTo(out.left);  // same size and type as prepare()d: no allocation
    frame_.right.copyTo(out.right);
    out.left_stamp_ns = frame_.left_stamp_ns;
    out.right_stamp_ns = frame_.right_stamp_ns;
    out.seq = frame_.seq;
    fresh_ = false;
    return true;
  }
  void deliver(const std::string& dir, const FrameRecord& f) {
    for (bool left : {true, false}) {
      const std::string path = dir + "/" + frame_file(f.index, left);
      const cv::Mat img = cv::imread(path, cv::IMREAD_UNCHANGED);
      // load_log checked that the file is a whole PNG of this size; this is damage inside it.
      if (img.type() != CV_8UC3 || img.cols != calib_.width || img.rows != calib_.height)
        throw std::runtime_error(path + ": cannot decode as a " + std::to_string(calib_.width) +
                                 "x" + std::to_string(calib_.height) + " 8-bit BGR image");
      img.copyTo(left ? frame_.left : frame_.right);
    }
    frame_.left_stamp_ns = f.left_stamp_ns;
    frame_.right_stamp_ns = f.right_stamp_ns;
    frame_.seq = f.seq;
    fresh_ = true;
  }

 private:
  StereoCalibration calib_;
  hal::StereoFrame frame_;
  bool fresh_ = false;
};

class ReplayLaser final : public hal::RangeScanner, ReplayDevice {
 public:
  explicit ReplayLaser(const hal::ScannerMount& m) : ReplayDevice("laser"), mount_(m) {}
  NEARFAR_REPLAY_LIFECYCLE
  hal::ScannerMount mount() const override { return mount_; }
  bool read_latest(hal::RangeScan& out) override { return slot.take(active(), out); }
  Latest<hal::RangeScan> slot;

 private:
  hal::ScannerMount mount_;
};

class ReplayPose final : public hal::PoseSource, ReplayDevice {
 public:
  ReplayPose() : ReplayDevice("pose") {}
  NEARFAR_REPLAY_LIFECYCLE
  bool read_latest(hal::PoseEstimate& out) override { return slot.take(active(), out); }
  Latest<hal::PoseEstimate> slot;
};

class ReplayBumper final : public hal::Bumper, ReplayDevice {
 public:
  ReplayBumper() : ReplayDevice("bumper") {}
  NEARFAR_REPLAY_LIFECYCLE
  bool read_latest(hal::BumperState& out) override { return slot.take(active(), out); }
  Latest<hal::BumperState> slot;
};

class ReplayDrive final : public hal::DriveBase, ReplayDevice {
 public:
  ReplayDrive(const hal::DriveLimits& l, std::size_t expected_commands)
      : ReplayDevice("drive"), limits_(l) {
    // Room for as many commands as were recorded (and then some), so that command() on the
    // loop's path does not allocate.
    commanded_.reserve(expected_commands + 1024);
  }
  std::string_view name() const override { return name_; }
  bool configure() override { return do_configure(); }
  bool activate() override {
    quick_stopped_ = false;
    return do_activate();
  }
  void deactivate() override { do_deactivate(); }
  bool recover() override { return true; }
  hal::DeviceStatus status() const override { return make_status(); }
  hal::DriveLimits limits() const override { return limits_; }
  hal::DriveState drive_state() const override {
    if (!active()) return hal::DriveState::disabled;
    return quick_stopped_ ? hal::DriveState::quick_stop : hal::DriveState::enabled;
  }
  void command(const hal::WheelCommand& cmd) override {
    if (drive_state() == hal::DriveState::enabled) commanded_.push_back(cmd);
  }
  void quick_stop() override { quick_stopped_ = active(); }
  bool reset_fault() override { return true; }
  bool read_latest(hal::WheelOdometry& out) override { return slot.take(active(), out); }
  Latest<hal::WheelOdometry> slot;
  const std::vector<hal::WheelCommand>& commanded() const { return commanded_; }

 private:
  hal::DriveLimits limits_;
  bool quick_stopped_ = false;
  std::vector<hal::WheelCommand> commanded_;
};

#undef NEARFAR_REPLAY_LIFECYCLE

class Impl;

class ReplayClock final : public hal::Clock {
 public:
  ReplayClock(Impl& impl, std::int64_t start_ns, std::int64_t quantum_ns)
      : impl_(impl), now_(start_ns), quantum_(quantum_ns) {}
  std::int64_t now_ns() const override { return now_; }
  void sleep_until(std::int64_t t_ns) override;
  // A replayed cycle takes as long as it took when it was recorded: the clock moves on to the
  // time of the next recorded command (the one this computation is about to issue). Compute
  // time measured now would put the replay on another timeline, with other inputs visible at
  // each poll, and the commands would no longer be comparable. Past the recorded commands (or
  // when the next one is implausibly far), the measured time is charged like the simulator does.
  void charge(std::int64_t compute_ns) override;
  bool lockstep() const override { return true; }

 private:
  Impl& impl_;
  std::int64_t now_;
  std::int64_t quantum_;
};

class Impl final : public ReplayRobot {
 public:
  Impl(LoadedLog log, std::int64_t quantum_ns)
      : log_(std::move(log)),
        camera_(log_.header.calibration),
        laser_(log_.header.scanner_mount),
        drive_(log_.header.drive_limits, log_.streams[kCommands].size()),
        clock_(*this, log_.header.start_ns, quantum_ns) {
    advance_to(log_.header.start_ns);  // what was stamped before the start is there at once
  }

  hal::Clock& clock() override { return clock_; }
  hal::StereoCamera& camera() override { return camera_; }
  hal::RangeScanner& laser() override { return laser_; }
  hal::DriveBase& drive() override { return drive_; }
  hal::PoseSource& pose() override { return pose_; }
  hal::Bumper& bumper() override { return bumper_; }
  const ReplayInfo& info() const override { return log_.info; }
  const LogHeader& header() const override { return log_.header; }
  bool finished() const override {
    for (int s = 0; s < kStreamCount; ++s)
      if (cursor_[s] < log_.streams[s].size()) return false;
    return true;
  }
  std::int64_t last_stamp_ns() const override { return log_.last_stamp_ns; }
  std::vector<hal::WheelCommand> recorded_commands() const override {
    std::vector<hal::WheelCommand> out;
    out.reserve(log_.streams[kCommands].size());
    for (const StampedRecord& r : log_.streams[kCommands]) {
      hal::WheelCommand c;
      decode(r.view, c);  // load_log checked that it decodes
      out.push_back(c);
    }
    return out;
  }
  const std::vector<hal::WheelCommand>& commanded() const override { return drive_.commanded(); }

  // Stamp of the recorded command that the replayed loop will issue next (the n-th recorded
  // command once n have been issued), or -1 past the recording's commands.
  std::int64_t next_command_stamp() const {
    const std::vector<StampedRecord>& cmds = log_.streams[kCommands];
    const std::size_t n = drive_.commanded().size();
    return n < cmds.size() ? cmds[n].stamp_ns : -1;
  }

  // Delivers every record stamped <= t. Within a stream only the newest matters to a
  // latest-value slot, so only that one is decoded (for frames: read from its PNGs).
  void advance_to(std::int64_t t) {
    for (int s = 0; s < kStreamCount; ++s) {
      const std::vector<StampedRecord>& recs = log_.streams[s];
      std::size_t& c = cursor_[s];
      const std::size_t first = c;
      while (c < recs.size() && recs[c].stamp_ns <= t) ++c;
      if (c == first) continue;
      deliver(s, recs[c - 1].view);
    }
  }

 private:
  void deliver(int stream, const RecordView& r) {
    switch (stream) {
      case kFrames: {
        FrameRecord f;
        decode(r, f);
        camera_.deliver(log_.dir, f);
        break;
      }
      case kScans:
        laser_.slot.fresh = decode(r, laser_.slot.value);
        break;
      case kOdometry:
        drive_.slot.fresh = decode(r, drive_.slot.value);
        break;
      case kPoses:
        pose_.slot.fresh = decode(r, pose_.slot.value);
        break;
      case kBumper:
        bumper_.slot.fresh = decode(r, bumper_.slot.value);
        break;
      default:
        break;  // commands are not inputs: nothing to deliver
    }
  }

  LoadedLog log_;
  ReplayCamera camera_;
  ReplayLaser laser_;
  ReplayDrive drive_;
  ReplayPose pose_;
  ReplayBumper bumper_;
  ReplayClock clock_;
  std::array<std::size_t, kStreamCount> cursor_{};
};

void ReplayClock::charge(std::int64_t compute_ns) {
  if (compute_ns <= 0) return;
  const std::int64_t recorded = impl_.next_command_stamp();
  constexpr std::int64_t kMaxCycle = 2'000'000'000;
  if (recorded >= now_ && recorded - now_ <= kMaxCycle) {
    sleep_until(recorded);
    return;
  }
  sleep_until(now_ + (compute_ns + quantum_ - 1) / quantum_ * quantum_);
}

void ReplayClock::sleep_until(std::int64_t t_ns) {
  if (t_ns <= now_) return;
  impl_.advance_to(t_ns);
  now_ = t_ns;
}

}  // namespace

std::unique_ptr<ReplayRobot> open_replay(const std::string& dir, double compute_quantum_s) {
  if (!(compute_quantum_s > 0) || !std::isfinite(compute_quantum_s))
    throw std::invalid_argument("open_replay: compute quantum must be > 0 s, got " +
                                std::to_string(compute_quantum_s));
  const auto quantum_ns = static_cast<std::int64_t>(std::ceil(compute_quantum_s * 1e9));
  return std::make_unique<Impl>(load_log(dir), quantum_ns);
}

}  // namespace nearfar::replay
