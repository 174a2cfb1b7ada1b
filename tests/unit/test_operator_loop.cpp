// The control loop with the operator's link, on the simulated robot in lockstep: estop and its
// clearing, the bounded jog, a new goal, starting in hold, a recorder swapped in and out while
// the loop runs, and no allocation on the loop's thread with all of it attached. The shell's
// side of the link is played from the loop's stop condition, which runs on the loop's thread
// once per poll: deterministic, and exactly "between two polls".
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <functional>
#include <iterator>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "firmware/control_loop.hpp"
#include "firmware/fast_drive.hpp"
#include "firmware/navigator.hpp"
#include "firmware/operator_link.hpp"
#include "firmware/recorder.hpp"
#include "firmware/recorder_slot.hpp"
#include "firmware/robot_config.hpp"
#include "firmware/rt/alloc_counter.hpp"
#include "firmware/supervisor.hpp"
#include "hal/sim/sim_robot.hpp"
#include "sim_test_world.hpp"

// The allocation counter nearfard links (the library only has stand-ins that report it as
// unavailable): this binary measures the loop's thread as the firmware does.
#include "firmware/rt/alloc_counter.cpp"

using namespace nearfar;
using namespace nearfar::firmware;

namespace {

constexpr std::int64_t kMs = 1'000'000;
constexpr std::int64_t kS = 1'000'000'000;

// The simulated drive, seen through a spy: what the loop commanded, and when.
class SpyDrive final : public hal::DriveBase {
 public:
  SpyDrive(hal::DriveBase& inner, const hal::Clock& clock) : inner_(inner), clock_(clock) {}
  std::string_view name() const override { return inner_.name(); }
  bool configure() override { return inner_.configure(); }
  bool activate() override {
    ++activations;
    return inner_.activate();
  }
  void deactivate() override { inner_.deactivate(); }
  bool recover() override { return inner_.recover(); }
  hal::DeviceStatus status() const override { return inner_.status(); }
  hal::DriveLimits limits() const override { return inner_.limits(); }
  hal::DriveState drive_state() const override { return inner_.drive_state(); }
  void command(const hal::WheelCommand& cmd) override {
    ++commands;
    if (cmd.left_mps != 0.0 || cmd.right_mps != 0.0) ++nonzero_commands;
    if (armed) {
      armed = false;
      first_after_arming = cmd;
      first_after_arming_at_ns = clock_.now_ns();
    }
    inner_.command(cmd);
  }
  void quick_stop() override {
    ++quick_stops;
    inner_.quick_stop();
  }
  bool reset_fault() override { return inner_.reset_fault(); }
  bool read_latest(hal::WheelOdometry& out) override { return inner_.read_latest(out); }

  // Atomic: DriveBase::quick_stop may come from any thread (the shell's estop).
  std::atomic<int> quick_stops{0}, activations{0};
  int commands = 0, nonzero_commands = 0;
  // Armed by the test: the next command, and the loop's clock when it came.
  bool armed = false;
  hal::WheelCommand first_after_arming{};
  std::int64_t first_after_arming_at_ns = -1;

 private:
  hal::DriveBase& inner_;
  const hal::Clock& clock_;
};

// The simulated camera, through a spy that can hold the newest frame back for some polls: the
// loop then sees polls without a frame, whatever the machine's load does to the charged compute.
class SpyCamera final : public hal::StereoCamera {
 public:
  explicit SpyCamera(hal::StereoCamera& inner) : inner_(inner) {}
  std::string_view name() const override { return inner_.name(); }
  bool configure() override { return inner_.configure(); }
  bool activate() override { return inner_.activate(); }
  void deactivate() override { inner_.deactivate(); }
  bool recover() override { return inner_.recover(); }
  hal::DeviceStatus status() const override { return inner_.status(); }
  const StereoCalibration& calibration() const override { return inner_.calibration(); }
  bool read_latest(hal::StereoFrame& out) override {
    if (withhold_polls > 0) {
      --withhold_polls;
      return false;
    }
    return inner_.read_latest(out);
  }

  int withhold_polls = 0;

 private:
  hal::StereoCamera& inner_;
};

sim::SimRobotParams small_camera() {
  sim::SimRobotParams p;
  p.camera.width = 160;
  p.camera.height = 120;
  return p;
}

struct LoopRig {
  explicit LoopRig(Autonomy initial, std::int64_t max_jog_ns = 5 * kS)
      : world(sim::worlds_for_tests::textured_field()),
        robot(sim::make_sim_robot(world, small_camera())),
        camera(robot->camera()),
        drive(robot->drive(), robot->clock()),
        nav(nav_params_for(config(), world, drive.limits()), robot->camera().calibration(),
            world.goal),
        sup(drive, 400 * kMs, 1000 * kMs),
        loop(config().loop, {camera, drive, robot->pose(), robot->bumper()}, robot->clock(), nav,
             sup, nullptr) {
    for (hal::Device* d :
         std::initializer_list<hal::Device*>{&camera, &drive, &robot->pose(), &robot->bumper()})
      EXPECT_TRUE(d->activate()) << d->name();
    loop.attach({&link, &slot, initial, max_jog_ns});
  }
  static RobotConfig config() {
    RobotConfig c;
    c.sim = small_camera();
    return c;
  }
  // Runs the loop until `seconds` of simulated time; `each(now)` is the shell's side, called
  // between two polls.
  void run(double seconds, const std::function<void(std::int64_t)>& each) {
    const auto until = static_cast<std::int64_t>(seconds * 1e9);
    loop.run([&] {
      const std::int64_t now = robot->clock().now_ns();
      each(now);
      return now >= until;
    });
  }
  const OperatorView* view() { return link.fetch() ? &link.view() : nullptr; }
  double distance() const { return robot->truth().distance_m; }
  std::string why() { return view() ? std::string(view()->autonomy_why.data()) : ""; }

  sim::World world;
  std::unique_ptr<sim::SimRobot> robot;
  SpyCamera camera;
  SpyDrive drive;
  Navigator nav;
  Supervisor sup;
  OperatorLink link;
  RecorderSlot slot;
  ControlLoop loop;
};

OperatorCommand jog(double v, double w, std::int64_t duration_ns) {
  return {OperatorCommand::Kind::jog, v, w, duration_ns, hal::wall_ns()};
}

struct JogRun {
  double before_m = 0, moved_m = 0, last_second_m = 0, dx = 0, dy = 0, dyaw = 0;
  std::int64_t sent_ns = -1, jog_seen_ns = -1, hold_again_ns = -1;
  std::string why;
};

// From hold, a jog sent at 2 s; the run ends at 2 s + the jog's length + 2 s.
JogRun jog_run(std::int64_t max_jog_ns, double v, std::int64_t duration_ns, double w = 0.0) {
  LoopRig r(Autonomy::hold, max_jog_ns);
  JogRun j;
  Pose2 start;
  double at_send = 0, a_second_before_end = -1;
  const double end_s = 2.0 + static_cast<double>(duration_ns) * 1e-9 + 2.0;
  r.run(end_s, [&](std::int64_t now) {
    if (j.sent_ns < 0 && now >= 2 * kS) {
      at_send = r.distance();
      start = r.robot->truth().pose;
      ASSERT_TRUE(r.link.send(jog(v, w, duration_ns)));
      j.sent_ns = now;
    }
    if (j.sent_ns >= 0 && j.jog_seen_ns < 0 && r.loop.autonomy() == Autonomy::jog)
      j.jog_seen_ns = now;
    if (j.jog_seen_ns >= 0 && j.hold_again_ns < 0 && r.loop.autonomy() == Autonomy::hold)
      j.hold_again_ns = now;
    if (a_second_before_end < 0 && now >= static_cast<std::int64_t>((end_s - 1.0) * 1e9))
      a_second_before_end = r.distance();
  });
  j.before_m = at_send;
  j.moved_m = r.distance() - at_send;
  j.last_second_m = r.distance() - a_second_before_end;
  const Pose2 end = r.robot->truth().pose;
  j.dx = end.x - start.x;
  j.dy = end.y - start.y;
  j.dyaw = wrap_angle(end.yaw - start.yaw);
  j.why = r.why();
  return j;
}

}  // namespace

TEST(OperatorLoop, EstopStopsAtTheNextPollAndItsClearingLeavesHold) {
  LoopRig r(Autonomy::autonomous);
  const std::int64_t poll = LoopRig::config().loop.poll_ns;
  std::int64_t estop_at = -1, clear_at = -1, estop_seen_in_view = -1, hold_seen_in_view = -1;
  double at_estop = 0, settled = -1, at_clear = 0;
  int stops_before = 0, stops_after_link = 0, nonzero_at_estop = 0, nonzero_at_clear = 0;
  std::uint64_t frames_settled = 0, frames_at_clear = 0;
  bool next_poll_checked = false, clear_poll_checked = false;
  // What the first poll after the request did.
  struct {
    int commands_before = 0, commands = 0, quick_stops = 0;
    hal::WheelCommand last{};
    std::int64_t last_at_ns = 0;
    Autonomy loop = Autonomy::autonomous, view = Autonomy::autonomous;
    std::uint64_t estops = 0, frames = 0;
  } first;
  std::uint64_t frames_at_estop = 0;
  int activations_before = 0, activations_after = 0;
  Autonomy after_clear = Autonomy::estop;
  bool estop_held_in_view = true, quick_stop_held = true;
  std::uint64_t frames_before = 0;
  r.run(8.0, [&](std::int64_t now) {
    const OperatorView* v = r.view();
    if (estop_at >= 0 && !next_poll_checked) {
      next_poll_checked = true;
      first.commands = r.drive.commands;
      first.last = r.drive.first_after_arming;
      first.last_at_ns = r.drive.first_after_arming_at_ns;
      first.quick_stops = r.drive.quick_stops;
      first.loop = r.loop.autonomy();
      first.view = v ? v->autonomy : Autonomy::hold;
      first.estops = r.loop.stats().estops;
      first.frames = r.loop.stats().cycles;
    }
    if (estop_at >= 0 && estop_seen_in_view < 0 && v && v->autonomy == Autonomy::estop)
      estop_seen_in_view = now;
    if (estop_seen_in_view >= 0 && clear_at < 0) {
      estop_held_in_view &= v->autonomy == Autonomy::estop;
      if (now > estop_at + 200 * kMs)
        quick_stop_held &= r.drive.drive_state() == hal::DriveState::quick_stop;
    }
    // Between two frames (the previous poll processed one), and the next poll has none: the
    // loop's compute is charged to simulated time as its CPU time, which a loaded machine or a
    // sanitizer build stretches past the next frame's capture, so the spy holds it back.
    const std::uint64_t frames = r.loop.stats().cycles;
    const bool frame_just_processed = frames != frames_before;
    frames_before = frames;
    if (estop_at < 0 && now >= 3 * kS && frame_just_processed) {
      r.camera.withhold_polls = 1;
      at_estop = r.distance();
      r.drive.armed = true;
      stops_before = r.drive.quick_stops;
      first.commands_before = r.drive.commands;
      nonzero_at_estop = r.drive.nonzero_commands;
      frames_at_estop = frames;
      r.link.estop(hal::wall_ns());
      stops_after_link = r.drive.quick_stops;
      estop_at = now;
    }
    if (settled < 0 && now >= 4 * kS) {
      settled = r.distance();
      frames_settled = r.loop.stats().cycles;
    }
    if (clear_at >= 0 && !clear_poll_checked) {
      clear_poll_checked = true;
      activations_after = r.drive.activations;
      after_clear = r.loop.autonomy();
    }
    if (clear_at >= 0 && hold_seen_in_view < 0 && v && v->autonomy == Autonomy::hold &&
        v->drive_state == hal::DriveState::enabled)
      hold_seen_in_view = now;
    if (clear_at < 0 && now >= 6 * kS) {
      at_clear = r.distance();
      frames_at_clear = r.loop.stats().cycles;
      nonzero_at_clear = r.drive.nonzero_commands;
      activations_before = r.drive.activations;
      ASSERT_TRUE(r.link.send({OperatorCommand::Kind::clear_estop, 0, 0, 0, hal::wall_ns()}));
      clear_at = now;
    }
  });
  ASSERT_GE(estop_at, 0);
  ASSERT_GE(clear_at, 0);
  EXPECT_GT(at_estop, 0.3) << "the robot should have been driving when the estop came";

  // The link quick-stops the drive at once, from the caller's thread; the loop does it again
  // at its next poll, latches estop and commands zero in that same poll.
  EXPECT_EQ(stops_after_link, stops_before + 1);
  EXPECT_EQ(first.quick_stops, stops_before + 2);
  EXPECT_EQ(to_string(first.loop), to_string(Autonomy::estop));
  EXPECT_EQ(first.estops, 1u);
  EXPECT_GT(first.commands, first.commands_before) << "no command in the first poll";
  EXPECT_EQ(first.frames, frames_at_estop) << "the first poll had a frame: choose another time";
  EXPECT_EQ(first.last.left_mps, 0.0);
  EXPECT_EQ(first.last.right_mps, 0.0);
  EXPECT_GE(first.last_at_ns, estop_at);
  EXPECT_LE(first.last_at_ns, estop_at + poll);
  EXPECT_EQ(to_string(first.view), to_string(Autonomy::estop))
      << "the view published by the first poll after the estop should say so (it was seen "
      << (estop_seen_in_view - estop_at) / kMs << " ms after the request)";
  ASSERT_GE(estop_seen_in_view, 0);
  EXPECT_LE(estop_seen_in_view - estop_at, 150 * kMs) << "not even at the next frame";
  EXPECT_TRUE(estop_held_in_view);
  EXPECT_TRUE(quick_stop_held) << "the drive left quick stop before the clear";

  // At rest and kept there, while frames keep coming.
  EXPECT_LT(at_clear - settled, 0.005) << "moved after the estop had settled";
  // (The camera gives 30 in these 2 s; a loaded machine stretches the charged compute.)
  EXPECT_GE(frames_at_clear - frames_settled, 10u) << "the loop stopped taking frames";
  EXPECT_EQ(nonzero_at_clear, nonzero_at_estop) << "a non-zero command after the estop";

  // Cleared: hold, the drive enabled again, and the robot stays where it is.
  EXPECT_EQ(activations_after, activations_before + 1);
  EXPECT_EQ(to_string(after_clear), to_string(Autonomy::hold));
  ASSERT_GE(hold_seen_in_view, 0);
  EXPECT_LE(hold_seen_in_view - clear_at, 150 * kMs);
  EXPECT_EQ(r.why(), "estop cleared");
  EXPECT_EQ(r.drive.drive_state(), hal::DriveState::enabled);
  EXPECT_LT(r.distance() - at_clear, 0.005) << "clearing the estop must not drive";
  EXPECT_EQ(r.drive.nonzero_commands, nonzero_at_estop);
  EXPECT_EQ(r.loop.stats().estops, 1u);
  const OperatorView* v = r.view();
  ASSERT_NE(v, nullptr);
  EXPECT_EQ(v->estops, 1u);
  EXPECT_GE(v->estop_reaction_ms, 0.0);
}

TEST(OperatorLoop, AJogMovesTheRobotForwardThenHoldsByItself) {
  const JogRun j = jog_run(5 * kS, 0.5, 1 * kS);
  EXPECT_LT(j.before_m, 1e-3) << "hold moved the robot before the jog";
  // 0.5 m/s for 1 s, ramping up and down at the drive's 1 m/s^2: 0.5 m, give or take a frame.
  EXPECT_NEAR(j.moved_m, 0.5, 0.1);
  EXPECT_GT(j.dx, 0.9 * j.moved_m) << "not forward";
  EXPECT_LT(std::fabs(j.dy), 0.05);
  ASSERT_GE(j.jog_seen_ns, 0);
  ASSERT_GE(j.hold_again_ns, 0) << "the jog never ended";
  EXPECT_GE(j.hold_again_ns - j.sent_ns, 1 * kS);
  EXPECT_LE(j.hold_again_ns - j.sent_ns, 1 * kS + 150 * kMs);
  EXPECT_EQ(j.why, "jog ended");
  EXPECT_LT(j.last_second_m, 0.005) << "still moving after the jog";
}

TEST(OperatorLoop, AJogWithPositiveWTurnsLeftOnTheSpot) {
  // REP-103: W is counter-clockwise. 0.5 rad/s for 1 s, the wheels ramping to +-0.15 m/s.
  const JogRun j = jog_run(5 * kS, 0.0, 1 * kS, 0.5);
  EXPECT_NEAR(j.dyaw, 0.5, 0.1);
  EXPECT_LT(std::hypot(j.dx, j.dy), 0.05) << "a turn on the spot moved the robot";
  EXPECT_EQ(j.why, "jog ended");
}

TEST(OperatorLoop, AJogLongerThanTheLimitIsCutToIt) {
  const JogRun capped = jog_run(1 * kS, 0.5, 3 * kS);
  ASSERT_GE(capped.hold_again_ns, 0) << "the jog never ended";
  EXPECT_LE(capped.hold_again_ns - capped.sent_ns, 1 * kS + 150 * kMs);
  EXPECT_NEAR(capped.moved_m, 0.5, 0.1) << "drove for longer than max_jog_ns";
  const JogRun one_second = jog_run(5 * kS, 0.5, 1 * kS);
  EXPECT_NEAR(capped.moved_m, one_second.moved_m, 0.05);
  EXPECT_LT(capped.last_second_m, 0.005);
}

TEST(OperatorLoop, AGoalFromTheOperatorIsNavigatedTo) {
  LoopRig r(Autonomy::hold);
  const Vec2 goal{6.0, 1.5};
  std::int64_t sent = -1, seen = -1;
  double before = 0;
  Vec2 seen_goal{};
  std::string seen_why;
  r.run(7.0, [&](std::int64_t now) {
    const OperatorView* v = r.view();
    if (sent >= 0 && seen < 0 && v && v->autonomy == Autonomy::autonomous) {
      seen = now;
      seen_goal = v->goal;
      seen_why = v->autonomy_why.data();
    }
    if (sent < 0 && now >= 2 * kS) {
      before = r.distance();
      ASSERT_TRUE(r.link.send({OperatorCommand::Kind::goal, goal.x, goal.y, 0, hal::wall_ns()}));
      sent = now;
    }
  });
  EXPECT_LT(before, 1e-3);
  ASSERT_GE(seen, 0) << "the view never said autonomous";
  EXPECT_LE(seen - sent, 150 * kMs);
  EXPECT_DOUBLE_EQ(seen_goal.x, goal.x);
  EXPECT_DOUBLE_EQ(seen_goal.y, goal.y);
  EXPECT_EQ(seen_why, "new goal from the operator");
  EXPECT_DOUBLE_EQ(r.nav.goal().x, goal.x);
  EXPECT_DOUBLE_EQ(r.nav.goal().y, goal.y);
  EXPECT_EQ(to_string(r.loop.autonomy()), to_string(Autonomy::autonomous));
  const Pose2 p = r.robot->truth().pose;
  EXPECT_LT(std::hypot(goal.x - p.x, goal.y - p.y), std::hypot(goal.x, goal.y) - 1.0)
      << "did not head for the goal: at " << p.x << ", " << p.y;
  EXPECT_GT(p.y, 0.05) << "the goal is to the left";
}

TEST(OperatorLoop, StartingInHoldNeverMovesTheRobot) {
  LoopRig r(Autonomy::hold);
  bool always_hold = true;
  int views = 0;
  r.run(5.0, [&](std::int64_t) {
    if (const OperatorView* v = r.view()) {
      ++views;
      always_hold &= v->autonomy == Autonomy::hold;
    }
  });
  EXPECT_GT(r.loop.stats().cycles, 50u);
  EXPECT_GT(views, 0);
  EXPECT_TRUE(always_hold);
  EXPECT_EQ(r.why(), "waiting for a goal");
  EXPECT_LT(r.distance(), 1e-3);
  EXPECT_EQ(r.drive.nonzero_commands, 0);
  // It keeps commanding zero, every frame (a drive's command watchdog sees a live loop).
  EXPECT_GE(static_cast<std::uint64_t>(r.drive.commands), r.loop.stats().cycles);
}

TEST(OperatorLoop, ARecorderInstalledAndRemovedWhileTheLoopRuns) {
  const std::string dir = (std::filesystem::temp_directory_path() /
                           ("nearfar_oploop_rec_" + std::to_string(::getpid())))
                              .string();
  std::filesystem::remove_all(dir);
  LoopRig r(Autonomy::autonomous);
  RecorderConfig rc;
  rc.dir = dir;
  rc.calibration = r.robot->camera().calibration();
  rc.scanner_mount = r.robot->laser().mount();
  rc.drive_limits = r.drive.limits();
  rc.description = "test_operator_loop";
  Recorder rec(rc, r.robot->clock());
  rec.start();
  // Lockstep outruns a disk: the world waits for the writer instead of the ring dropping
  // (as fast_drive does; it costs no simulated time).
  r.robot->add_periodic(5 * kMs, [&rec](std::int64_t) {
    while (rec.frames_pending() + 2 >= rec.frame_capacity() && !rec.stats().failed)
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
  });
  std::uint64_t at_install = 0, at_remove = 0;
  Recorder* removed = nullptr;
  bool installed = false, taken = false;
  r.run(5.0, [&](std::int64_t now) {
    if (!installed && now >= 1 * kS) {
      r.slot.install(&rec);
      at_install = r.loop.stats().cycles;
      installed = true;
    }
    if (!taken && now >= 3 * kS) {
      removed = r.slot.remove();
      at_remove = r.loop.stats().cycles;
      taken = true;
    }
  });
  rec.stop();
  ASSERT_TRUE(taken);
  EXPECT_EQ(removed, &rec);
  EXPECT_EQ(r.slot.current(), nullptr);
  const RecorderStats s = rec.stats();
  EXPECT_FALSE(s.failed) << rec.error();
  EXPECT_EQ(s.dropped_total, 0u);
  ASSERT_GT(at_remove - at_install, 20u);
  // Exactly the frames the loop processed while the recorder was in the slot.
  EXPECT_EQ(s.frames_written, at_remove - at_install);
  EXPECT_GT(s.records_written, s.frames_written) << "commands, poses, odometry too";
  EXPECT_TRUE(std::filesystem::exists(dir + "/records.bin"));
  // The loop ran on, unaffected, after the recorder was taken out.
  EXPECT_GT(r.loop.stats().cycles - at_remove, 20u);
  EXPECT_EQ(r.loop.stats().deadline_misses, 0u);
  EXPECT_GT(r.distance(), 1.0);
  std::filesystem::remove_all(dir);
}

TEST(OperatorLoop, NoHeapAllocationAfterWarmUpWithTheLinkAttached) {
  if (!rt::alloc_counting_available())
    GTEST_SKIP() << "rt/alloc_counter.cpp is not linked into this binary: nothing counts";
  // The counter counts on a watched thread (a check that this test can fail).
  const std::uint64_t c0 = rt::watched_allocations();
  rt::watch_this_thread(true);
  auto* volatile probe = new std::vector<int>(8);
  delete probe;
  rt::watch_this_thread(false);
  ASSERT_GE(rt::watched_allocations() - c0, 2u);

  LoopRig r(Autonomy::autonomous);
  // The shell's side, allocation-free itself (the stop condition runs on the watched thread):
  // commands after warm-up (30 frames, 2 s) through every path of the loop's handling.
  struct Step {
    std::int64_t at_ns;
    int what;  // 0 hold, 1 jog, 2 goal, 3 resume, 4 estop, 5 clear
  };
  static constexpr Step kScript[] = {{3 * kS, 0}, {3500 * kMs, 1}, {5 * kS, 2}, {5500 * kMs, 3},
                                     {6 * kS, 4}, {6500 * kMs, 5}, {7 * kS, 3}};
  std::size_t next = 0;
  std::uint64_t frames_seen = 0;
  r.run(8.0, [&](std::int64_t now) {
    if (const OperatorView* v = r.view()) frames_seen = v->frames;
    if (next == std::size(kScript) || now < kScript[next].at_ns) return;
    using K = OperatorCommand::Kind;
    switch (kScript[next].what) {
      case 0:
        r.link.send({K::hold, 0, 0, 0, hal::wall_ns()});
        break;
      case 1:
        r.link.send(jog(0.3, 0.2, 300 * kMs));
        break;
      case 2:
        r.link.send({K::goal, 20.0, -2.0, 0, hal::wall_ns()});
        break;
      case 3:
        r.link.send({K::resume, 0, 0, 0, hal::wall_ns()});
        break;
      case 4:
        r.link.estop(hal::wall_ns());
        break;
      case 5:
        r.link.send({K::clear_estop, 0, 0, 0, hal::wall_ns()});
        break;
    }
    ++next;
  });
  const LoopStats& s = r.loop.stats();
  ASSERT_TRUE(s.alloc_counting);
  ASSERT_EQ(next, std::size(kScript));
  EXPECT_GT(s.cycles, static_cast<std::uint64_t>(LoopRig::config().loop.warmup_cycles) + 60);
  EXPECT_EQ(s.operator_commands, std::size(kScript) - 1);  // estop goes around the ring
  EXPECT_EQ(s.estops, 1u);
  EXPECT_GT(frames_seen, 60u);
  EXPECT_EQ(s.heap_allocations_after_warmup, 0u);
  const OperatorView* v = r.view();
  ASSERT_NE(v, nullptr);
  EXPECT_TRUE(v->alloc_counting);
  EXPECT_EQ(v->heap_allocations_after_warmup, 0u);
  EXPECT_EQ(to_string(v->autonomy), to_string(Autonomy::autonomous));
}
