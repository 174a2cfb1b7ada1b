// The control loop on the simulated robot, in lockstep: budget enforcement, stale inputs, the
// supervisor against a stalled loop.
#include <gtest/gtest.h>

#include "firmware/control_loop.hpp"
#include "firmware/fast_drive.hpp"
#include "firmware/navigator.hpp"
#include "firmware/robot_config.hpp"
#include "firmware/supervisor.hpp"
#include "hal/sim/faults.hpp"
#include "hal/sim/sim_robot.hpp"
#include "sim_test_world.hpp"

using namespace nearfar;
using namespace nearfar::firmware;

namespace {
constexpr std::int64_t kMs = 1'000'000;

struct LoopRun {
  LoopStats stats;
  std::uint64_t trips = 0;
  std::int64_t trip_ns = -1, last_beat_ns = -1;
  sim::Truth truth;
};

// Runs the real loop for `seconds` of simulated time on the test field.
LoopRun run_loop(double seconds, const std::vector<std::string>& faults, LoopParams lp = {},
                 std::int64_t stall_at = -1, std::int64_t stall_ns = 0) {
  RobotConfig cfg;
  cfg.sim.camera.width = 160;
  cfg.sim.camera.height = 120;
  for (const std::string& f : faults) cfg.sim.faults.push_back(sim::parse_fault_arg(f));
  const sim::World world = sim::worlds_for_tests::textured_field();
  auto robot = sim::make_sim_robot(world, cfg.sim);
  Navigator nav(nav_params_for(cfg, world, robot->drive().limits()), robot->camera().calibration(),
                world.goal);
  // Sanitised builds compute slowly: the supervisor here only has to catch the injected stall.
  Supervisor sup(robot->drive(), 400 * kMs, 1000 * kMs);
  LoopRun r;
  robot->add_periodic(5 * kMs, [&](std::int64_t now) {
    if (sup.check(now) && r.trip_ns < 0) {
      r.trip_ns = now;
      r.last_beat_ns = sup.last_heartbeat_ns();
    }
  });
  for (hal::Device* d : std::initializer_list<hal::Device*>{&robot->camera(), &robot->drive(),
                                                            &robot->pose(), &robot->bumper()})
    d->activate();
  ControlLoop loop(lp, {robot->camera(), robot->drive(), robot->pose(), robot->bumper()},
                   robot->clock(), nav, sup, nullptr);
  if (stall_at >= 0) loop.inject_stall(stall_at, stall_ns);
  const auto until = static_cast<std::int64_t>(seconds * 1e9);
  loop.run([&] { return robot->clock().now_ns() >= until; });
  r.stats = loop.stats();
  r.trips = sup.trips();
  r.truth = robot->truth();
  return r;
}

}  // namespace

TEST(ControlLoop, DrivesTowardsTheGoalOnOpenGround) {
  const LoopRun r = run_loop(6.0, {});
  EXPECT_GT(r.stats.cycles, 60u);  // 15 Hz camera
  EXPECT_EQ(r.stats.deadline_misses, 0u);
  EXPECT_GT(r.truth.pose.x, 2.0);  // the goal is at +x
  EXPECT_EQ(r.truth.bumps, 0);
  EXPECT_GT(r.stats.latency.count(), 0u);
  EXPECT_LE(r.stats.latency.max_ms(), 300.0);
}

TEST(ControlLoop, ACycleThatWouldBreachTheBudgetCommandsAStop) {
  LoopParams lp;
  lp.budget_ns = 1 * kMs;  // nothing can be that fast: every cycle breaches
  const LoopRun r = run_loop(3.0, {}, lp);
  ASSERT_GT(r.stats.cycles, 20u);
  EXPECT_EQ(r.stats.deadline_misses, r.stats.cycles);
  EXPECT_GE(r.stats.stops_commanded, r.stats.cycles);
  EXPECT_LT(r.truth.distance_m, 0.01);  // never drove
}

TEST(ControlLoop, AFrozenCameraStopsTheRobot) {
  const LoopRun frozen = run_loop(5.0, {"camera:freeze@2+3"});
  const LoopRun until_freeze = run_loop(2.0, {});
  EXPECT_EQ(frozen.stats.stale_camera, 1u);  // one stop, then the drives hold it
  // After the freeze began: at most the 0.3 s age limit at <= 1 m/s, then the drive's ramp.
  EXPECT_GT(frozen.truth.distance_m, until_freeze.truth.distance_m - 0.05);
  EXPECT_LT(frozen.truth.distance_m, until_freeze.truth.distance_m + 0.9);
  EXPECT_LT(frozen.stats.cycles, 45u);  // no frames for the last 3 s
}

TEST(ControlLoop, AStalePoseStopsTheRobot) {
  const LoopRun r = run_loop(4.0, {"pose:freeze@1.5+10"});
  EXPECT_GT(r.stats.stale_pose, 10u);  // every frame after 0.5 s of silence
  const LoopRun healthy = run_loop(4.0, {});
  EXPECT_LT(r.truth.distance_m, healthy.truth.distance_m - 1.0);
}

TEST(ControlLoop, SupervisorStopsTheDrivesWhenTheLoopStalls) {
  // At 2 s the loop gets stuck in a 1.5 s computation (charged to the lockstep clock).
  const LoopRun r = run_loop(5.0, {}, {}, 2000 * kMs, 1500 * kMs);
  ASSERT_EQ(r.trips, 1u);
  EXPECT_LE(r.trip_ns - r.last_beat_ns, 400 * kMs + 5 * kMs);  // this test's 400 ms timeout
  EXPECT_GT(r.stats.supervisor_stops, 0u);
}
