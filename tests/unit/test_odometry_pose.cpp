// OdometryPose: differential-drive dead reckoning from wheel travel samples, fed the way
// CanDriveBase feeds it (cumulative travel per side), read through the PoseSource interface.
#include "hal/linux/odometry_pose.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace {

using nearfar::hal::Health;
using nearfar::hal::PoseEstimate;
using nearfar::hal::WheelOdometry;
using nearfar::linux_hal::OdometryPose;

constexpr double kPi = 3.14159265358979323846;
constexpr double kTrack = 0.6;
constexpr std::int64_t kMs = 1'000'000;

// Cumulative wheel travel, as a drive reports it, advanced by per-sample increments.
struct Wheels {
  OdometryPose& pose;
  WheelOdometry odo;
  void feed() {
    odo.stamp_ns += 10 * kMs;
    ++odo.seq;
    pose.feed(odo);
  }
  void move(double dl, double dr, int samples) {
    for (int i = 0; i < samples; ++i) {
      odo.left_m += dl;
      odo.right_m += dr;
      feed();
    }
  }
};

PoseEstimate latest(OdometryPose& pose) {
  PoseEstimate e;
  EXPECT_TRUE(pose.read_latest(e)) << "no new estimate";
  return e;
}

TEST(OdometryPose, StraightTravelMovesAlongXFromWhereverTheCountersStart) {
  OdometryPose pose(kTrack);
  ASSERT_TRUE(pose.activate());
  Wheels w{pose, {}};
  w.odo.left_m = 12.5;  // travel since the drives powered up: not a displacement
  w.odo.right_m = -3.0;
  w.feed();
  PoseEstimate e = latest(pose);
  EXPECT_EQ(e.pose.x, 0.0);
  EXPECT_EQ(e.pose.y, 0.0);
  EXPECT_EQ(e.pose.yaw, 0.0);
  w.move(0.01, 0.01, 200);
  e = latest(pose);
  EXPECT_NEAR(e.pose.x, 2.0, 1e-9);
  EXPECT_NEAR(e.pose.y, 0.0, 1e-12);
  EXPECT_NEAR(e.pose.yaw, 0.0, 1e-12);
  EXPECT_EQ(e.stamp_ns, w.odo.stamp_ns);
  EXPECT_EQ(e.seq, 201u) << "one estimate per sample";
  w.move(-0.01, -0.01, 50);  // reversing
  EXPECT_NEAR(latest(pose).pose.x, 1.5, 1e-9);
}

TEST(OdometryPose, TurnInPlaceChangesOnlyYawByTheWheelDifferenceOverTheTrack) {
  OdometryPose pose(kTrack);
  ASSERT_TRUE(pose.activate());
  Wheels w{pose, {}};
  w.feed();
  const double dr = 0.003, dl = -0.003;
  const int n = 100;
  w.move(dl, dr, n);
  const PoseEstimate e = latest(pose);
  EXPECT_NEAR(e.pose.yaw, n * (dr - dl) / kTrack, 1e-9) << "CCW (REP-103) for right > left";
  EXPECT_NEAR(e.pose.x, 0.0, 1e-12);
  EXPECT_NEAR(e.pose.y, 0.0, 1e-12);

  // Past +pi the yaw wraps into (-pi, pi].
  OdometryPose spin(kTrack);
  ASSERT_TRUE(spin.activate());
  Wheels s{spin, {}};
  s.feed();
  const double step = 0.01;  // yaw 2 * 0.01 / 0.6 per sample
  const int samples = 120;   // 4 rad in all
  s.move(-step, step, samples);
  const double yaw = latest(spin).pose.yaw;
  EXPECT_GT(yaw, -kPi);
  EXPECT_LE(yaw, kPi);
  EXPECT_NEAR(yaw, samples * 2 * step / kTrack - 2 * kPi, 1e-9);
}

TEST(OdometryPose, ConstantWheelSpeedsTraceACircularArc) {
  OdometryPose pose(kTrack);
  ASSERT_TRUE(pose.activate());
  Wheels w{pose, {}};
  w.feed();
  // Left 0.4 m/s, right 0.6 m/s: centre speed 0.5, yaw rate 0.2 / 0.6, radius 1.5 m.
  const double dt = 0.01, vl = 0.4, vr = 0.6;
  const double v = 0.5 * (vl + vr), w_rate = (vr - vl) / kTrack, radius = v / w_rate;
  const int n = 471;  // ~ a quarter turn
  w.move(vl * dt, vr * dt, n);
  const PoseEstimate e = latest(pose);
  const double theta = w_rate * dt * n;
  EXPECT_NEAR(e.pose.yaw, theta, 1e-9);
  // The midpoint rule is second order: small steps follow the circle closely.
  EXPECT_NEAR(e.pose.x, radius * std::sin(theta), 1e-4);
  EXPECT_NEAR(e.pose.y, radius * (1 - std::cos(theta)), 1e-4);
  EXPECT_GT(e.pose.y, 1.0) << "turned left";

  // The mirror image turns right by the same amount.
  OdometryPose mirror(kTrack);
  ASSERT_TRUE(mirror.activate());
  Wheels m{mirror, {}};
  m.feed();
  m.move(vr * dt, vl * dt, n);
  const PoseEstimate me = latest(mirror);
  EXPECT_NEAR(me.pose.x, e.pose.x, 1e-12);
  EXPECT_NEAR(me.pose.y, -e.pose.y, 1e-12);
  EXPECT_NEAR(me.pose.yaw, -e.pose.yaw, 1e-12);
}

TEST(OdometryPose, SigmaGrowsWithTheDistanceTravelledInEitherDirection) {
  OdometryPose pose(kTrack);
  ASSERT_TRUE(pose.activate());
  Wheels w{pose, {}};
  w.feed();
  PoseEstimate e = latest(pose);
  EXPECT_EQ(e.sigma_xy_m, 0.0);
  EXPECT_EQ(e.sigma_yaw_rad, 0.0);
  double last_xy = 0, last_yaw = 0;
  for (int leg = 0; leg < 4; ++leg) {
    const double d = leg % 2 == 0 ? 0.01 : -0.01;  // forward, back: the pose returns, the
    w.move(d, d, 100);                             // uncertainty does not
    e = latest(pose);
    EXPECT_GT(e.sigma_xy_m, last_xy) << leg;
    EXPECT_GT(e.sigma_yaw_rad, last_yaw) << leg;
    last_xy = e.sigma_xy_m;
    last_yaw = e.sigma_yaw_rad;
  }
  EXPECT_NEAR(e.pose.x, 0.0, 1e-9);
  // Twice as far, twice the sigma: it is proportional to the distance, not to the pose.
  const double at4m = e.sigma_xy_m;
  w.move(0.01, 0.01, 400);
  EXPECT_NEAR(latest(pose).sigma_xy_m, 2 * at4m, 1e-9);
}

TEST(OdometryPose, NothingIsDeliveredBeforeActivateNorAfterDeactivate) {
  OdometryPose pose(kTrack);
  EXPECT_EQ(pose.status().health, Health::inactive);
  Wheels w{pose, {}};
  w.feed();
  w.move(0.01, 0.01, 10);
  PoseEstimate e;
  EXPECT_FALSE(pose.read_latest(e));
  ASSERT_TRUE(pose.activate());
  EXPECT_EQ(pose.status().health, Health::active);
  ASSERT_TRUE(pose.read_latest(e)) << "the newest estimate, integrated while inactive";
  EXPECT_NEAR(e.pose.x, 0.1, 1e-9);
  EXPECT_FALSE(pose.read_latest(e)) << "nothing new since";
  w.move(0.01, 0.01, 1);
  pose.deactivate();
  EXPECT_FALSE(pose.read_latest(e));
  EXPECT_EQ(pose.status().health, Health::inactive);
}

TEST(OdometryPose, ATrackThatIsNotPositiveThrowsNamingIt) {
  for (const double track : {0.0, -0.6, std::numeric_limits<double>::quiet_NaN()}) {
    try {
      OdometryPose pose(track);
      ADD_FAILURE() << "accepted track " << track;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("track_m"), std::string::npos) << e.what();
    }
  }
  EXPECT_NO_THROW(OdometryPose(1e-3));
}

}  // namespace
