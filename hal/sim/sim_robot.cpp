#include "hal/sim/sim_robot.hpp"

#include <algorithm>
#include <cmath>
#include <deque>

#include "hal/sim/eye_thread.hpp"
#include "hal/sim/sim_devices.hpp"
#include "hal/sim/wire_laser.hpp"

namespace nearfar::sim {
namespace {

constexpr std::int64_t kNs = 1'000'000'000;
inline std::int64_t to_ns(double s) {
  return static_cast<std::int64_t>(std::llround(s * 1e9));
}

std::uint64_t mix(std::uint64_t seed, std::uint64_t salt) {
  std::uint64_t z = seed * 0x9e3779b97f4a7c15ull + salt * 0xbf58476d1ce4e5b9ull + 1;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

DeviceId device_id(const std::string& name) {
  if (name == "camera") return kCamera;
  if (name == "laser") return kLaser;
  if (name == "drive") return kDrive;
  if (name == "pose") return kPose;
  return kBumper;
}

double unit(std::mt19937_64& rng) {
  return static_cast<double>(rng() >> 11) * 0x1.0p-53;
}

// What the fault schedule says about one device at one instant.
struct FaultNow {
  bool freeze = false, disconnect = false, fault = false;
  double drop = 0.0, noise = 0.0;
};

class Impl;

class SimClock final : public hal::Clock {
 public:
  SimClock(Impl& impl, std::int64_t quantum_ns) : impl_(impl), quantum_(quantum_ns) {}
  std::int64_t now_ns() const override { return now_; }
  void sleep_until(std::int64_t t_ns) override;
  void charge(std::int64_t compute_ns) override {
    if (compute_ns <= 0) return;
    sleep_until(now_ + (compute_ns + quantum_ - 1) / quantum_ * quantum_);
  }
  bool lockstep() const override { return true; }

 private:
  Impl& impl_;
  std::int64_t quantum_;
  std::int64_t now_ = 0;
};

class Impl final : public SimRobot {
 public:
  Impl(World world, const SimRobotParams& p)
      : world_(std::move(world)),
        params_(p),
        index_(world_, 4.0),
        renderer_(world_, p.camera),
        laser_model_(p.laser),
        drive_model_(p.drive),
        pose_model_(p.pose),
        camera_(shared_),
        laser_(shared_),
        drive_(shared_),
        pose_dev_(shared_),
        bumper_(shared_),
        sim_clock_(*this, to_ns(p.compute_quantum_s)),
        wall_clock_(true),
        dt_ns_(to_ns(p.physics_dt_s)) {
    for (int d = 0; d < kDeviceCount; ++d) {
      rng_[d].seed(mix(p.seed, static_cast<std::uint64_t>(d) + 1));
      shared_.present[d] = true;
    }
    faults_ = world_.faults;
    faults_.insert(faults_.end(), p.faults.begin(), p.faults.end());
    shared_.calibration = renderer_.calibration();
    shared_.laser_mount = p.laser.mount;
    shared_.drive_limits = {p.drive.track_m, p.drive.max_speed_mps, p.drive.max_accel_mps2};
    const auto& c = shared_.calibration;
    shared_.frames.prepare([&](hal::StereoFrame& f) {
      f.left.create(c.height, c.width, CV_8UC3);
      f.right.create(c.height, c.width, CV_8UC3);
    });
    pose_ = world_.start;
    truth_.pose = pose_;
    truth_.path.push_back({pose_.x, pose_.y});
    history_.push_back({0, pose_});
    frame_period_ns_ = to_ns(1.0 / p.camera.fps);
    scan_period_ns_ = to_ns(p.laser.revolution_s);
    odo_period_ns_ = to_ns(1.0 / p.odometry_hz);
    pose_period_ns_ = to_ns(1.0 / p.pose_hz);
    if (p.realtime) right_eye_ = std::make_unique<EyeThread>(world_, p.camera);
    if (p.wire.laser) wire_laser_ = std::make_unique<WireLaser>(p.laser);
    if (p.wire.drive) wire_drive_ = std::make_unique<WireDrive>(p.wire.drive_params);
  }
  ~Impl() override { stop(); }

  hal::Clock& clock() override {
    return params_.realtime ? static_cast<hal::Clock&>(wall_clock_) : sim_clock_;
  }
  hal::StereoCamera& camera() override { return camera_; }
  hal::RangeScanner& laser() override { return laser_; }
  hal::DriveBase& drive() override { return drive_; }
  hal::PoseSource& pose() override { return pose_dev_; }
  hal::Bumper& bumper() override { return bumper_; }
  const World& world() const override { return world_; }
  const SimRobotParams& params() const override { return params_; }
  void set_frame_tap(FrameTap tap) override { tap_ = std::move(tap); }
  drivers::can::InprocBus* can_bus() override {
    return wire_drive_ ? &wire_drive_->bus() : nullptr;
  }
  std::string laser_device() const override {
    return wire_laser_ ? wire_laser_->device_path() : std::string();
  }
  void add_periodic(std::int64_t period_ns, std::function<void(std::int64_t)> task) override {
    periodic_.push_back({period_ns, t_ + period_ns, std::move(task)});
  }

  void start() override {
    if (!params_.realtime || thread_.joinable()) return;
    running_ = true;
    thread_ = std::thread([this] {
      while (running_.load()) {
        const std::int64_t t = wall_clock_.now_ns();
        // stop() is checked every step: on a CPU too slow for the world (an emulated guest),
        // catching up takes longer than the wall time it catches up on, and a stop must not
        // wait for it.
        while (t_ + dt_ns_ <= t && running_.load(std::memory_order_relaxed)) step();
        wall_clock_.sleep_until(t + dt_ns_);
      }
    });
  }
  void stop() override {
    running_ = false;
    if (thread_.joinable()) thread_.join();
  }

  bool finished() const override { return finished_.load(std::memory_order_relaxed); }
  double time_s() const override {
    return static_cast<double>(t_now_.load(std::memory_order_relaxed)) / kNs;
  }
  Truth truth() const override {
    std::lock_guard<std::mutex> lock(truth_mutex_);
    return truth_;
  }

  void advance_to(std::int64_t t_ns) {
    while (t_ + dt_ns_ <= t_ns) step();
  }

 private:
  FaultNow faults_at(DeviceId dev, double t_s) const {
    FaultNow f;
    for (const FaultSpec& s : faults_) {
      if (device_id(s.device) != dev || t_s < s.start_s || t_s >= s.start_s + s.duration_s)
        continue;
      if (s.kind == "freeze") f.freeze = true;
      if (s.kind == "disconnect") f.disconnect = true;
      if (s.kind == "fault") f.fault = true;
      if (s.kind == "drop") f.drop = std::max(f.drop, s.probability);
      if (s.kind == "noise") f.noise = std::max(f.noise, s.magnitude);
    }
    return f;
  }

  Pose2 pose_at(std::int64_t t) const {
    if (t <= history_.front().first) return history_.front().second;
    for (std::size_t i = 1; i < history_.size(); ++i) {
      if (history_[i].first < t) continue;
      const auto& [ta, a] = history_[i - 1];
      const auto& [tb, b] = history_[i];
      const double k = static_cast<double>(t - ta) / static_cast<double>(tb - ta);
      return {a.x + k * (b.x - a.x), a.y + k * (b.y - a.y),
              wrap_angle(a.yaw + k * wrap_angle(b.yaw - a.yaw))};
    }
    return history_.back().second;
  }

  void step_drive(const FaultNow& f) {
    if (wire_drive_) {
      // The drives on the wire decide; the wheels follow what the emulated motors do.
      wire_drive_->step(t_, f.fault, f.disconnect);
      drive_model_.follow(wire_drive_->left_mps(), wire_drive_->right_mps());
      return;
    }
    // Requests from the firmware, applied in the order a drive controller would.
    const std::uint32_t en = shared_.enable_req.load(), dis = shared_.disable_req.load();
    const std::uint32_t qs = shared_.quick_stop_req.load(), rs = shared_.reset_req.load();
    hal::DriveState st = shared_.drive_state.load();
    const bool cause = f.fault || f.disconnect;
    shared_.drive_fault_active = cause;
    shared_.present[kDrive] = !f.disconnect;
    if (cause && st != hal::DriveState::fault) {
      st = hal::DriveState::fault;
      shared_.drive_fault_code = f.disconnect ? 0x8130u : 0x2310u;  // heartbeat / over-current
    }
    if (rs != seen_reset_ && st == hal::DriveState::fault && !cause) {
      st = hal::DriveState::disabled;
      shared_.drive_fault_code = 0;
    }
    if (dis != seen_disable_ && st != hal::DriveState::fault) st = hal::DriveState::disabled;
    if (en != seen_enable_ && st == hal::DriveState::disabled) st = hal::DriveState::enabled;
    if (qs != seen_quick_ && st == hal::DriveState::enabled) st = hal::DriveState::quick_stop;
    if (en != seen_enable_ && st == hal::DriveState::quick_stop) st = hal::DriveState::enabled;
    seen_enable_ = en;
    seen_disable_ = dis;
    seen_quick_ = qs;
    seen_reset_ = rs;
    shared_.drive_state = st;
    if (st == hal::DriveState::enabled) {
      if (drive_model_.quick_stopped()) drive_model_.release_quick_stop();
      if (shared_.commands.fetch()) {
        const hal::WheelCommand& c = shared_.commands.read_buffer();
        drive_model_.set_target(c.left_mps, c.right_mps);
      }
    } else if (st == hal::DriveState::disabled) {
      drive_model_.stop();
    } else {
      drive_model_.quick_stop();  // quick stop, and the fault reaction of a CiA 402 drive
    }
  }

  void step() {
    t_ += dt_ns_;
    t_now_.store(t_, std::memory_order_relaxed);
    const double ts = static_cast<double>(t_) / kNs;
    step_drive(faults_at(kDrive, ts));
    const float slip = world_.materials[world_.ground.at(pose_.x, pose_.y)].slip;
    const Pose2 delta = drive_model_.step(params_.physics_dt_s, slip, rng_[kDrive]);
    const Pose2 next = pose_.compose(delta);
    int hit = first_collision(world_, index_, next, params_.footprint, scratch_);
    bool bumped_now = false;
    if (hit >= 0) {
      drive_model_.halt();
      bumped_now = true;
    }
    const bool contact =
        hit >= 0 || front_contact(world_, index_, pose_, params_.footprint, scratch_);
    {
      std::lock_guard<std::mutex> lock(truth_mutex_);
      if (!bumped_now) {
        truth_.distance_m += std::hypot(next.x - pose_.x, next.y - pose_.y);
        since_bump_m_ += std::hypot(next.x - pose_.x, next.y - pose_.y);
        const Vec2 a{pose_.x, pose_.y}, b{next.x, next.y};
        if (const Region* fin = world_.region("finish"); fin && fin->crossed(a, b)) finish(ts);
        if (!world_.region("finish")) {
          if (const Region* g = world_.region("goal"); g && g->contains(b)) finish(ts);
        }
        if (const Region* de = world_.region("dead_end"); de && de->contains(b))
          truth_.dead_end_entered = true;
        pose_ = next;
        const Vec2& last = truth_.path.back();
        if (std::hypot(pose_.x - last.x, pose_.y - last.y) > 0.2) truth_.path.push_back(b);
      }
      // Pushing on against the same obstacle is one bump: a new one needs 10 cm of free travel.
      if (bumped_now && since_bump_m_ >= 0.1) {
        since_bump_m_ = 0.0;
        ++truth_.bumps;
        const int ob = world_.primitives[static_cast<std::size_t>(hit)].obstacle;
        truth_.bumped.push_back(
            {ob >= 0 ? world_.obstacles[static_cast<std::size_t>(ob)].name : "?",
             ts,
             {pose_.x, pose_.y}});
      }
      truth_.time_s = ts;
      truth_.pose = pose_;
    }
    if (contact && !in_contact_) ++presses_;
    in_contact_ = contact;
    history_.push_back({t_, pose_});
    while (history_.size() > 2 && history_.front().first < t_ - scan_period_ns_ * 2)
      history_.pop_front();
    publish_sensors(ts, contact);
    for (Periodic& p : periodic_) {
      if (t_ < p.next) continue;
      p.next += p.period;
      p.task(t_);
    }
  }

  void finish(double ts) {
    if (!truth_.finished) truth_.finish_time_s = ts;
    truth_.finished = true;
    finished_ = true;
  }

  void publish_sensors(double ts, bool contact) {
    const FaultNow fc = faults_at(kCamera, ts), fl = faults_at(kLaser, ts);
    const FaultNow fp = faults_at(kPose, ts), fb = faults_at(kBumper, ts);
    shared_.present[kCamera] = !fc.disconnect;
    shared_.present[kLaser] = !fl.disconnect;
    shared_.present[kPose] = !fp.disconnect;
    shared_.present[kBumper] = !fb.disconnect;
    if (t_ >= next_frame_) {
      next_frame_ += frame_period_ns_;
      capture_frame(fc);
    }
    if (t_ >= next_scan_ + scan_period_ns_) {
      // The scan that started at next_scan_ has completed its revolution.
      laser_model_.set_noise_scale(1.0 + 10.0 * fl.noise);
      hal::RangeScan& s = shared_.scans.write_buffer();
      laser_model_.scan(
          world_, index_, [this](std::int64_t t) { return pose_at(t); }, next_scan_, rng_[kLaser],
          s);
      s.seq = ++scan_seq_;
      const bool dropped = fl.drop > 0.0 && unit(rng_[kLaser]) < fl.drop;
      if (!fl.freeze && !fl.disconnect && !dropped) shared_.scans.publish();
      if (wire_laser_) wire_laser_->offer(s, dropped);
      next_scan_ += scan_period_ns_;
      std::lock_guard<std::mutex> lock(truth_mutex_);
      ++truth_.scans;
    }
    if (wire_laser_) wire_laser_->step(t_, fl.disconnect, fl.freeze);
    if (t_ >= next_odo_ && !faults_at(kDrive, ts).disconnect) {
      next_odo_ += odo_period_ns_;
      hal::WheelOdometry& o = shared_.odometry.write_buffer();
      o = drive_model_.odometry(t_);
      o.seq = ++odo_seq_;
      shared_.odometry.publish();
    }
    if (t_ >= next_pose_) {
      next_pose_ += pose_period_ns_;
      pose_model_.set_scale(1.0 + 10.0 * fp.noise);
      hal::PoseEstimate est =
          pose_model_.step(pose_, static_cast<double>(pose_period_ns_) / kNs, t_, rng_[kPose]);
      est.seq = ++pose_seq_;
      if (!fp.freeze && !fp.disconnect) {
        shared_.poses.write_buffer() = est;
        shared_.poses.publish();
      }
    }
    if (!fb.freeze && !fb.disconnect) {
      hal::BumperState& b = shared_.bumper.write_buffer();
      b = {t_, contact, presses_, ++bumper_seq_};
      shared_.bumper.publish();
    }
  }

  void capture_frame(const FaultNow& f) {
    // Auto-exposure hunting: a bounded random walk of the gain.
    if (params_.camera.exposure_jitter > 0.0) {
      gain_ *= std::exp(params_.camera.exposure_jitter * (unit(rng_[kCamera]) * 2.0 - 1.0));
      gain_ = std::clamp(gain_, 0.7, 1.3);
    }
    const float noise = static_cast<float>(params_.camera.noise_sigma + 25.0 * f.noise);
    hal::StereoFrame& fr = shared_.frames.write_buffer();
    const std::uint64_t noise_seed = mix(params_.seed, 1000 + frame_index_);
    const auto gain_left = static_cast<float>(gain_);
    const auto gain_right = static_cast<float>(gain_ * (1.0 + params_.camera.gain_mismatch));
    if (right_eye_) {  // real time: the two views at once (hal/sim/eye_thread.hpp)
      const CameraPose cam = renderer_.camera_pose(pose_);
      right_eye_->start(renderer_.right_of(cam), fr.right, gain_right, noise,
                        StereoRenderer::right_noise_seed(noise_seed));
      renderer_.render_view(cam, fr.left, tap_ ? &depth_ : nullptr, gain_left, noise, noise_seed);
      right_eye_->wait();
    } else {
      renderer_.render(pose_, fr.left, fr.right, tap_ ? &depth_ : nullptr, gain_left, gain_right,
                       noise, noise_seed);
    }
    fr.left_stamp_ns = fr.right_stamp_ns = t_;
    fr.seq = ++frame_index_;
    if (tap_) tap_(frame_index_ - 1, fr.left, fr.right, depth_);
    const bool dropped = f.drop > 0.0 && unit(rng_[kCamera]) < f.drop;
    std::lock_guard<std::mutex> lock(truth_mutex_);
    ++truth_.frames;
    if (f.freeze || f.disconnect || dropped) {
      ++truth_.frames_dropped;
      shared_.errors[kCamera].fetch_add(dropped ? 1 : 0);
      return;
    }
    shared_.frames.publish();
  }

  World world_;
  SimRobotParams params_;
  PrimitiveIndex index_;
  StereoRenderer renderer_;
  LaserModel laser_model_;
  DiffDriveModel drive_model_;
  DriftingPose pose_model_;
  SimShared shared_;
  SimCamera camera_;
  SimLaser laser_;
  SimDrive drive_;
  SimPose pose_dev_;
  SimBumper bumper_;
  SimClock sim_clock_;
  hal::MonotonicClock wall_clock_;
  std::int64_t dt_ns_;
  std::int64_t t_ = 0;
  std::int64_t frame_period_ns_, scan_period_ns_, odo_period_ns_, pose_period_ns_;
  std::int64_t next_frame_ = 0, next_scan_ = 0, next_odo_ = 0, next_pose_ = 0;
  std::uint64_t frame_index_ = 0, scan_seq_ = 0, odo_seq_ = 0, pose_seq_ = 0, bumper_seq_ = 0;
  std::uint32_t seen_enable_ = 0, seen_disable_ = 0, seen_quick_ = 0, seen_reset_ = 0;
  std::mt19937_64 rng_[kDeviceCount];
  std::vector<FaultSpec> faults_;
  Pose2 pose_;
  std::deque<std::pair<std::int64_t, Pose2>> history_;
  std::vector<int> scratch_;
  bool in_contact_ = false;    // the bumper is touching something
  double since_bump_m_ = 1e9;  // free travel since the last bump
  std::uint64_t presses_ = 0;
  double gain_ = 1.0;
  cv::Mat depth_;
  FrameTap tap_;
  struct Periodic {
    std::int64_t period, next;
    std::function<void(std::int64_t)> task;
  };
  std::vector<Periodic> periodic_;
  std::unique_ptr<EyeThread> right_eye_;  // real time only
  std::unique_ptr<WireLaser> wire_laser_;
  std::unique_ptr<WireDrive> wire_drive_;
  mutable std::mutex truth_mutex_;
  Truth truth_;
  std::atomic<bool> running_{false};
  std::atomic<bool> finished_{false};
  std::atomic<std::int64_t> t_now_{0};
  std::thread thread_;
};

void SimClock::sleep_until(std::int64_t t_ns) {
  if (t_ns <= now_) return;
  impl_.advance_to(t_ns);
  now_ = t_ns;
}

}  // namespace

std::unique_ptr<SimRobot> make_sim_robot(World world, const SimRobotParams& params) {
  return std::make_unique<Impl>(std::move(world), params);
}

}  // namespace nearfar::sim
