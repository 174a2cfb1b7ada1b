// V4l2Camera (hal/linux) over two fake V4L2 devices (fake_v4l2_device.hpp) with a rectified
// calibration: the size check, frames and their stamps on the HAL's timeline, the lifecycle,
// and a camera unplugged and back. The fakes never wait, so nothing here does either; the
// reopen backoff is made 1 ns so that the next pump is past it.
#include "hal/linux/v4l2_camera.hpp"

#include <gtest/gtest.h>

#include <memory>
#include <stdexcept>
#include <string>

#include "nav/stereo/camera_info.hpp"

#include "alloc_probe.hpp"
#include "fake_v4l2_device.hpp"

namespace {

using namespace nearfar;
using drivers::v4l2::monotonic_now_ns;
using hal::Health;
using test::FakeDevice;
using test::FakeDevices;

constexpr std::int64_t kMs = 1'000'000;
constexpr int kW = 320, kH = 240, kFps = 30;
constexpr std::int64_t kHalfFrameNs = 1'000'000'000 / (2 * kFps);

StereoCalibration calibration(int w = kW, int h = kH) {
  StereoCalibration c;
  c.width = w;
  c.height = h;
  c.fx = c.fy = 0.9 * w;
  c.cx = 0.5 * w - 0.5;
  c.cy = 0.5 * h - 0.5;
  c.baseline_m = 0.12;
  return c;
}

linux_hal::V4l2CameraParams camera_params() {
  linux_hal::V4l2CameraParams p;
  p.capture.left_path = "/dev/video0";
  p.capture.right_path = "/dev/video2";
  p.capture.width = kW;
  p.capture.height = kH;
  p.capture.fps = kFps;
  p.capture.min_backoff_ns = 1;
  p.capture.max_backoff_ns = 1000;
  p.rig = rig_from_rectified(calibration());
  p.mount.mount_x_m = 0.25;
  p.mount.mount_y_m = 0.06;
  p.mount.camera_height_m = 0.85;
  p.mount.camera_pitch_deg = 12;
  return p;
}

FakeDevice::Options fake(const char* path, int fd_base, std::uint8_t salt) {
  FakeDevice::Options o;
  o.path = path;
  o.fd_base = fd_base;
  o.salt = salt;
  o.sizes = {{kW, kH}};
  return o;
}

::testing::AssertionResult shows(const cv::Mat& img, const FakeDevice& dev, std::uint32_t seq) {
  if (img.cols != kW || img.rows != kH || img.type() != CV_8UC3)
    return ::testing::AssertionFailure() << "image " << img.cols << "x" << img.rows;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x)
      for (int c = 0; c < 3; ++c)
        if (img.at<cv::Vec3b>(y, x)[c] != dev.sample(seq, x, y, c))
          return ::testing::AssertionFailure()
                 << "pixel (" << x << ", " << y << ") is not frame " << seq << " of " << dev.path();
  return ::testing::AssertionSuccess();
}

struct Rig {
  FakeDevice left{fake("/dev/video0", 100, 0)};
  FakeDevice right{fake("/dev/video2", 2000, 77)};
  FakeDevices io{{&left, &right}};
  // The HAL's timeline: CLOCK_MONOTONIC shifted to start at 7 s, as MonotonicClock shifts it.
  const std::int64_t base_ns = monotonic_now_ns();
  const std::int64_t shift_ns = 7'000'000'000 - base_ns;
  std::int64_t built_before = 0, built_after = 0;  // CLOCK_MONOTONIC around the constructor
  std::unique_ptr<linux_hal::V4l2Camera> cam;
  hal::StereoFrame frame;
  std::uint32_t next_seq = 0;
  // The fakes' (monotonic) stamps, whole microseconds as a struct timeval carries them.
  std::int64_t next_stamp = base_ns / 1000 * 1000 + 1000 * kMs;

  explicit Rig(const linux_hal::V4l2CameraParams& p = camera_params()) {
    built_before = monotonic_now_ns();
    cam = std::make_unique<linux_hal::V4l2Camera>(p, io,
                                                  [this] { return monotonic_now_ns() + shift_ns; });
    built_after = monotonic_now_ns();
    cam->prepare(frame);
  }
  Health health() const { return cam->status().health; }
  std::string detail() const { return std::string(cam->status().detail_view()); }
  // Both cameras deliver their next frame, the right one 3 ms after the left one.
  void deliver() {
    ASSERT_TRUE(left.deliver(next_seq, next_stamp));
    ASSERT_TRUE(right.deliver(next_seq, next_stamp + 3 * kMs));
    ++next_seq;
    next_stamp += 33 * kMs;
  }
  // Pumps until pred() holds, at most n times.
  template <class P>
  bool pump_until(P pred, int n = 1000) {
    for (int i = 0; i < n; ++i) {
      if (pred()) return true;
      cam->pump(10);
    }
    return pred();
  }
};

TEST(V4l2Camera, ACalibrationOfAnotherSizeIsRejectedNamingBothSizes) {
  FakeDevice dev(fake("/dev/video0", 100, 0));
  linux_hal::V4l2CameraParams p = camera_params();
  p.rig = rig_from_rectified(calibration(640, 480));
  try {
    linux_hal::V4l2Camera cam(p, dev, [] { return std::int64_t{0}; });
    ADD_FAILURE() << "accepted a 640x480 calibration for a 320x240 capture";
  } catch (const std::invalid_argument& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("640x480"), std::string::npos) << what;
    EXPECT_NE(what.find("320x240"), std::string::npos) << what;
  }
  EXPECT_EQ(dev.opens, 0) << "nothing opened";
}

TEST(V4l2Camera, DeliversRectifiedPairsStampedMidExposureOnTheHalTimeline) {
  Rig rig;
  EXPECT_EQ(rig.cam->name(), "camera");
  EXPECT_EQ(rig.health(), Health::unconfigured);
  const StereoCalibration& c = rig.cam->calibration();
  EXPECT_EQ(c.width, kW);
  EXPECT_EQ(c.height, kH);
  EXPECT_DOUBLE_EQ(c.fx, 0.9 * kW);
  EXPECT_DOUBLE_EQ(c.baseline_m, 0.12);
  EXPECT_DOUBLE_EQ(c.camera_height_m, 0.85) << "the mount comes from the robot config";
  EXPECT_DOUBLE_EQ(c.camera_pitch_deg, 12);
  EXPECT_DOUBLE_EQ(c.mount_x_m, 0.25);

  ASSERT_TRUE(rig.cam->configure());
  rig.cam->pump(10);
  EXPECT_EQ(rig.left.opens, 1);
  EXPECT_TRUE(rig.left.streaming());
  EXPECT_TRUE(rig.right.streaming());
  EXPECT_EQ(rig.health(), Health::inactive) << "streaming, not activated";
  rig.deliver();
  rig.cam->pump(10);
  EXPECT_FALSE(rig.cam->read_latest(rig.frame)) << "nothing before activate";

  ASSERT_TRUE(rig.cam->activate());
  rig.cam->pump(10);
  EXPECT_EQ(rig.health(), Health::active);
  EXPECT_TRUE(rig.cam->recover());
  // The pair published while inactive is the newest one: it is handed over now.
  ASSERT_TRUE(rig.cam->read_latest(rig.frame));
  EXPECT_TRUE(shows(rig.frame.left, rig.left, 0));
  std::uint64_t last_seq = rig.frame.seq;

  // offset = now() - CLOCK_MONOTONIC, taken once in the constructor: known to within the time
  // the constructor took.
  const std::int64_t slack = rig.built_after - rig.built_before;
  for (int k = 0; k < 5; ++k) {
    const std::int64_t left_raw = rig.next_stamp, right_raw = rig.next_stamp + 3 * kMs;
    const std::uint32_t seq = rig.next_seq;
    rig.deliver();
    rig.cam->pump(10);
    ASSERT_TRUE(rig.cam->read_latest(rig.frame)) << k;
    EXPECT_FALSE(rig.cam->read_latest(rig.frame)) << "one pair, delivered once";
    EXPECT_EQ(rig.frame.seq, last_seq + 1);
    last_seq = rig.frame.seq;
    EXPECT_TRUE(shows(rig.frame.left, rig.left, seq)) << k;
    EXPECT_TRUE(shows(rig.frame.right, rig.right, seq)) << k;
    // Start of exposure (the fakes' flag) + half a frame, moved onto the HAL's timeline.
    const std::int64_t l_err = rig.frame.left_stamp_ns - (left_raw + rig.shift_ns + kHalfFrameNs);
    const std::int64_t r_err = rig.frame.right_stamp_ns - (right_raw + rig.shift_ns + kHalfFrameNs);
    EXPECT_LE(l_err, 1) << k;
    EXPECT_GE(l_err, -slack - 1) << k;
    EXPECT_EQ(r_err, l_err) << "one offset for both";
    EXPECT_EQ(rig.frame.right_stamp_ns - rig.frame.left_stamp_ns, 3 * kMs);
  }
  EXPECT_EQ(rig.cam->status().errors, 0u);

  rig.cam->deactivate();
  rig.deliver();
  rig.cam->pump(10);
  EXPECT_FALSE(rig.cam->read_latest(rig.frame));
  EXPECT_EQ(rig.health(), Health::inactive);
}

TEST(V4l2Camera, AnUnpluggedCameraIsAFaultAndFramesFlowAgainOnceItIsBack) {
  Rig rig;
  ASSERT_TRUE(rig.cam->activate());
  rig.cam->pump(10);
  rig.deliver();
  rig.cam->pump(10);
  ASSERT_TRUE(rig.cam->read_latest(rig.frame));
  ASSERT_EQ(rig.health(), Health::active);

  rig.left.unplug(true);
  ASSERT_TRUE(rig.right.deliver(rig.next_seq, rig.next_stamp + 3 * kMs));
  rig.cam->pump(10);
  EXPECT_EQ(rig.health(), Health::fault);
  EXPECT_NE(rig.detail().find("/dev/video0"), std::string::npos) << rig.detail();
  EXPECT_GE(rig.cam->status().errors, 1u) << "the loss is counted";
  EXPECT_FALSE(rig.cam->recover());
  for (int k = 0; k < 20; ++k) {  // the other camera keeps delivering; no pair can form
    ++rig.next_seq;
    rig.next_stamp += 33 * kMs;
    rig.right.deliver(rig.next_seq, rig.next_stamp + 3 * kMs);
    rig.cam->pump(10);
    EXPECT_FALSE(rig.cam->read_latest(rig.frame)) << k;
  }
  EXPECT_EQ(rig.health(), Health::fault) << "it stays one while the camera is gone";
  EXPECT_GE(rig.cam->status().errors, 3u) << "the loss and the failed reopens";

  rig.left.replug();
  ASSERT_TRUE(rig.pump_until([&] { return rig.left.streaming(); })) << rig.detail();
  rig.cam->pump(10);
  EXPECT_EQ(rig.health(), Health::active) << rig.detail();
  EXPECT_TRUE(rig.cam->recover());
  rig.next_stamp += 33 * kMs;
  const std::uint32_t seq = rig.next_seq;
  rig.deliver();
  ASSERT_TRUE(rig.pump_until([&] { return rig.cam->read_latest(rig.frame); }, 10));
  EXPECT_TRUE(shows(rig.frame.left, rig.left, seq));
  EXPECT_TRUE(shows(rig.frame.right, rig.right, seq));
  EXPECT_EQ(rig.frame.seq, 2u) << "the second pair delivered";
  EXPECT_EQ(rig.left.open_fds(), 1) << "the lost descriptor was closed";
}

TEST(V4l2Camera, DownscalesToTheOutputWidthWithAMatchingCalibration) {
  linux_hal::V4l2CameraParams p = camera_params();
  p.output_width = kW / 2;
  Rig rig(p);
  const StereoCalibration& c = rig.cam->calibration();
  EXPECT_EQ(c.width, kW / 2);
  EXPECT_EQ(c.height, kH / 2);
  EXPECT_NEAR(c.fx, 0.45 * kW, 1e-9);
  EXPECT_DOUBLE_EQ(c.camera_height_m, 0.85);
  EXPECT_EQ(rig.frame.left.cols, kW / 2);
  ASSERT_TRUE(rig.cam->activate());
  rig.cam->pump(10);
  rig.deliver();
  rig.cam->pump(10);
  ASSERT_TRUE(rig.cam->read_latest(rig.frame));
  ASSERT_EQ(rig.frame.left.size(), cv::Size(kW / 2, kH / 2));
  // A 2x2 box average of the fake's pattern.
  for (const auto& [x, y] : {std::pair{0, 0}, std::pair{37, 11}, std::pair{159, 119}}) {
    for (int ch = 0; ch < 3; ++ch) {
      int sum = 0;
      for (int dy = 0; dy < 2; ++dy)
        for (int dx = 0; dx < 2; ++dx) sum += rig.left.sample(0, 2 * x + dx, 2 * y + dy, ch);
      EXPECT_NEAR(rig.frame.left.at<cv::Vec3b>(y, x)[ch], sum / 4.0, 1.0) << x << "," << y;
    }
  }
}

TEST(V4l2Camera, ReadLatestDoesNotAllocate) {
  ASSERT_EQ(probe_news(), 2) << "the allocation probe counts";
  Rig rig;
  ASSERT_TRUE(rig.cam->activate());
  rig.cam->pump(10);
  int frames = 0;
  long news = 0, mallocs = 0;
  for (int k = 0; k < 5; ++k) {
    rig.deliver();
    rig.cam->pump(10);
    const Allocations a = count_allocations([&] {
      frames += rig.cam->read_latest(rig.frame);
      rig.cam->status();
    });
    news += a.news;
    mallocs += a.mallocs > 0 ? a.mallocs : 0;
  }
  EXPECT_EQ(frames, 5);
  EXPECT_EQ(news, 0);
  EXPECT_EQ(mallocs, 0);
}

}  // namespace
