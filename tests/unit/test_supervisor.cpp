// The stall watchdog against the simulated drive, in lockstep simulated time.
#include <gtest/gtest.h>

#include "firmware/supervisor.hpp"
#include "hal/sim/sim_robot.hpp"
#include "sim_test_world.hpp"

using namespace nearfar;

namespace {
constexpr std::int64_t kMs = 1'000'000;

struct Rig {
  std::unique_ptr<sim::SimRobot> robot;
  std::unique_ptr<firmware::Supervisor> sup;
  std::int64_t tripped_at = -1;
};

Rig make_rig() {
  sim::SimRobotParams p;
  p.camera.width = 160;
  p.camera.height = 120;
  Rig r;
  r.robot = sim::make_sim_robot(sim::worlds_for_tests::textured_field(), p);
  r.sup = std::make_unique<firmware::Supervisor>(r.robot->drive(), 100 * kMs, 500 * kMs);
  firmware::Supervisor* sup = r.sup.get();
  std::int64_t* at = &r.tripped_at;
  r.robot->add_periodic(5 * kMs, [sup, at](std::int64_t now) {
    if (sup->check(now)) *at = now;
  });
  for (hal::Device* d : {static_cast<hal::Device*>(&r.robot->drive()),
                         static_cast<hal::Device*>(&r.robot->camera())})
    d->activate();
  return r;
}

// A loop that ticks every 20 ms, driving forward at 1 m/s.
void tick_until(Rig& r, std::int64_t until) {
  hal::Clock& c = r.robot->clock();
  while (c.now_ns() + 20 * kMs <= until) {
    c.sleep_until(c.now_ns() + 20 * kMs);
    r.sup->heartbeat(c.now_ns());
    if (!r.sup->tripped()) r.robot->drive().command({1.0, 1.0, c.now_ns()});
  }
}

}  // namespace

TEST(Supervisor, FrozenLoopStopsTheDrivesWithin100msOfSimTime) {
  Rig r = make_rig();
  tick_until(r, 2000 * kMs);
  ASSERT_EQ(r.sup->trips(), 0u);
  const std::int64_t last_beat = r.sup->last_heartbeat_ns();
  // The loop freezes: stuck in a 1 s computation, charged to the lockstep clock.
  r.robot->clock().charge(1000 * kMs);
  ASSERT_EQ(r.sup->trips(), 1u);
  EXPECT_GT(r.tripped_at - last_beat, 100 * kMs);
  EXPECT_LE(r.tripped_at - last_beat, 105 * kMs);  // one 5 ms check period late at most
  EXPECT_EQ(r.robot->drive().drive_state(), hal::DriveState::quick_stop);
  // From 1 m/s at 3 m/s^2 the robot stands still well within the frozen second.
  const double x = r.robot->truth().pose.x;
  r.robot->clock().charge(200 * kMs);
  EXPECT_EQ(r.robot->truth().pose.x, x);
  EXPECT_TRUE(r.sup->tripped());
}

TEST(Supervisor, ClearsOnlyAfterTheLoopTicksNormallyAgain) {
  Rig r = make_rig();
  tick_until(r, 500 * kMs);
  r.robot->clock().charge(300 * kMs);
  ASSERT_TRUE(r.sup->tripped());
  tick_until(r, r.robot->clock().now_ns() + 300 * kMs);
  EXPECT_TRUE(r.sup->tripped());  // 300 ms healthy < 500 ms clear_after
  tick_until(r, r.robot->clock().now_ns() + 300 * kMs);
  EXPECT_FALSE(r.sup->tripped());
  EXPECT_EQ(r.sup->trips(), 1u);
}

// A loop whose start-up outlasts the timeout (FAR-OD's worker warming up) has commanded
// nothing yet: the supervisor arms at its first tick, and from then on catches a freeze.
TEST(Supervisor, ArmsAtTheLoopsFirstTick) {
  Rig r = make_rig();
  r.robot->clock().charge(400 * kMs);
  EXPECT_EQ(r.sup->trips(), 0u);
  EXPECT_FALSE(r.sup->tripped());
  tick_until(r, r.robot->clock().now_ns() + 500 * kMs);
  EXPECT_EQ(r.sup->trips(), 0u);
  r.robot->clock().charge(300 * kMs);
  EXPECT_EQ(r.sup->trips(), 1u);
  EXPECT_EQ(r.robot->drive().drive_state(), hal::DriveState::quick_stop);
}

TEST(Supervisor, HealthyLoopNeverTrips) {
  Rig r = make_rig();
  tick_until(r, 3000 * kMs);
  EXPECT_EQ(r.sup->trips(), 0u);
  EXPECT_GT(r.robot->truth().distance_m, 1.5);
}
