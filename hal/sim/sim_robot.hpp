#pragma once
// The simulated robot: one world, the robot's physics, and its five devices behind the HAL
// interfaces. The firmware cannot tell it from the real robot except through truth(), which
// exists for reports and tests and is never read on the control path.
//
// Time: in lockstep (default) the robot owns a simulated clock that advances only when the
// firmware sleeps or charges compute time (hal::Clock::charge, rounded up to
// `compute_quantum_s` so that runs stay bit-for-bit repeatable while the compute stays within a
// quantum). With `realtime`, a thread steps the world against CLOCK_MONOTONIC.
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "hal/bumper.hpp"
#include "hal/clock.hpp"
#include "hal/drive_base.hpp"
#include "hal/pose_source.hpp"
#include "hal/range_scanner.hpp"
#include "hal/sim/collision.hpp"
#include "hal/sim/drive_model.hpp"
#include "hal/sim/laser_model.hpp"
#include "hal/sim/pose_model.hpp"
#include "hal/sim/renderer.hpp"
#include "hal/sim/wire_drive.hpp"
#include "hal/sim/world.hpp"
#include "hal/stereo_camera.hpp"

namespace nearfar::sim {

// --hal mixed: devices served on the wire by emulators of the real ones, for the real drivers.
struct WireParams {
  bool laser = false;  // a URG-04LX emulator on a pty (hal/sim/wire_laser.hpp)
  bool drive = false;  // two CiA 402 drive emulators on a CAN bus (hal/sim/wire_drive.hpp)
  WireDriveParams drive_params;
};

struct SimRobotParams {
  CameraParams camera;
  LaserParams laser;
  DriveParams drive;
  Footprint footprint;
  PoseNoiseParams pose;
  double physics_dt_s = 0.005;
  double compute_quantum_s = 0.01;
  double odometry_hz = 100.0;
  double pose_hz = 50.0;
  std::uint64_t seed = 1;
  bool realtime = false;
  std::vector<FaultSpec> faults;  // in addition to the world file's
  WireParams wire;
};

// One bump: what was hit, when, and where the robot stood (its centre, world frame).
struct Bump {
  std::string obstacle;  // the world file's name, "?" for an unnamed primitive
  double time_s = 0.0;
  Vec2 at;
};

// What really happened, for reports.
struct Truth {
  double time_s = 0.0;
  Pose2 pose;
  double distance_m = 0.0;
  int bumps = 0;
  std::vector<Bump> bumped;  // one per bump
  bool dead_end_entered = false;
  bool finished = false;  // crossed "finish", or entered "goal" when there is no finish line
  double finish_time_s = 0.0;
  std::vector<Vec2> path;  // every ~0.2 m
  std::uint64_t frames = 0, scans = 0, frames_dropped = 0;
};

class SimRobot;

// Called with each rendered frame (before faults): frame index, left, right, depth (mm).
using FrameTap = std::function<void(std::uint64_t, const cv::Mat&, const cv::Mat&, const cv::Mat&)>;

std::unique_ptr<SimRobot> make_sim_robot(World world, const SimRobotParams& params);

class SimRobot {
 public:
  virtual ~SimRobot() = default;
  virtual hal::Clock& clock() = 0;
  virtual hal::StereoCamera& camera() = 0;
  virtual hal::RangeScanner& laser() = 0;
  virtual hal::DriveBase& drive() = 0;
  virtual hal::PoseSource& pose() = 0;
  virtual hal::Bumper& bumper() = 0;
  virtual const World& world() const = 0;
  virtual const SimRobotParams& params() const = 0;
  // Realtime: starts the physics thread (lockstep: nothing to start).
  virtual void start() = 0;
  virtual void stop() = 0;
  virtual Truth truth() const = 0;
  // The referee's flag, cheap and allocation-free (the loop's stop condition polls it).
  virtual bool finished() const = 0;
  virtual double time_s() const = 0;
  // Renders with depth for every frame and calls `tap` (set before start; sim thread).
  virtual void set_frame_tap(FrameTap tap) = 0;
  // Runs `task(now_ns)` every period of simulated time, from inside the simulation's stepping
  // (lockstep only: in real time the firmware runs its own threads). This is how the
  // firmware's supervisor watches a loop that is stuck in a long computation in lockstep.
  virtual void add_periodic(std::int64_t period_ns, std::function<void(std::int64_t)> task) = 0;
  // With wire.laser: the serial device the laser emulator serves (a stable link to its pty);
  // "" otherwise. laser() then still reads the model directly (for comparisons).
  virtual std::string laser_device() const = 0;
  // With wire.drive: the CAN bus the drive emulators are on (attach the master to it); null
  // otherwise. drive() then still drives the model directly.
  virtual drivers::can::InprocBus* can_bus() = 0;
};

}  // namespace nearfar::sim
