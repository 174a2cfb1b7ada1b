// Stereo from V4L2: the pure pairer (skew bound, which frame is dropped, order), the
// side-by-side split, and StereoCapture over two fake devices (fake_v4l2_device.hpp) and over
// one side-by-side device, including a camera lost and back, and no allocation per pair.
#include "drivers/v4l2/stereo_capture.hpp"

#include <gtest/gtest.h>

#include <string>

#include "fake_v4l2_device.hpp"

#include "alloc_probe.hpp"

namespace {

using namespace nearfar::drivers::v4l2;
using nearfar::test::FakeDevice;
using nearfar::test::FakeDevices;

constexpr std::int64_t kMs = 1'000'000;

TEST(StereoPairer, PairsWithinTheSkewBoundAndDropsTheOlderFrameBeyondIt) {
  StereoPairer p(10 * kMs);
  EXPECT_EQ(p.offer(Side::left, 100 * kMs), Offer::waiting);
  EXPECT_EQ(p.offer(Side::right, 110 * kMs), Offer::paired) << "exactly at the bound";
  EXPECT_EQ(p.left_stamp_ns(), 100 * kMs);
  EXPECT_EQ(p.right_stamp_ns(), 110 * kMs);

  EXPECT_EQ(p.offer(Side::left, 200 * kMs), Offer::waiting);
  EXPECT_EQ(p.offer(Side::right, 210 * kMs + 1), Offer::waiting) << "1 ns beyond: left dropped";
  EXPECT_EQ(p.stats().dropped_left, 1u);
  EXPECT_TRUE(p.waiting(Side::right));
  EXPECT_FALSE(p.waiting(Side::left));
  EXPECT_EQ(p.offer(Side::left, 215 * kMs), Offer::paired);
  EXPECT_EQ(p.right_stamp_ns(), 210 * kMs + 1);

  // A frame older than the other side's waiting one, and too far from it: the new one goes.
  EXPECT_EQ(p.offer(Side::right, 300 * kMs), Offer::waiting);
  EXPECT_EQ(p.offer(Side::left, 280 * kMs), Offer::dropped);
  EXPECT_TRUE(p.waiting(Side::right));
  EXPECT_EQ(p.stats().dropped_left, 2u);
  EXPECT_EQ(p.stats().dropped_right, 0u);
  EXPECT_EQ(p.stats().pairs, 2u);
  EXPECT_EQ(p.stats().out_of_order, 0u);
}

TEST(StereoPairer, KeepsTheNewestFrameOfASide) {
  StereoPairer p(5 * kMs);
  EXPECT_EQ(p.offer(Side::left, 0), Offer::waiting);
  EXPECT_EQ(p.offer(Side::left, 33 * kMs), Offer::waiting);  // the first is superseded
  EXPECT_EQ(p.offer(Side::left, 66 * kMs), Offer::waiting);
  EXPECT_EQ(p.stats().dropped_left, 2u);
  EXPECT_EQ(p.offer(Side::right, 64 * kMs), Offer::paired);
  EXPECT_EQ(p.left_stamp_ns(), 66 * kMs);
}

TEST(StereoPairer, FramesNotNewerThanTheirSideAreDroppedSoPairsStayInOrder) {
  StereoPairer p(20 * kMs);
  EXPECT_EQ(p.offer(Side::left, 100 * kMs), Offer::waiting);
  EXPECT_EQ(p.offer(Side::right, 105 * kMs), Offer::paired);
  // Late frames of either side (a re-queued old buffer, a clock step back): never paired.
  EXPECT_EQ(p.offer(Side::right, 105 * kMs), Offer::dropped);
  EXPECT_EQ(p.offer(Side::left, 90 * kMs), Offer::dropped);
  EXPECT_EQ(p.stats().out_of_order, 2u);
  EXPECT_EQ(p.offer(Side::left, 133 * kMs), Offer::waiting);
  EXPECT_EQ(p.offer(Side::left, 120 * kMs), Offer::dropped) << "older than the waiting one";
  EXPECT_TRUE(p.waiting(Side::left));
  EXPECT_EQ(p.offer(Side::right, 138 * kMs), Offer::paired);
  EXPECT_EQ(p.left_stamp_ns(), 133 * kMs);
  EXPECT_EQ(p.stats().out_of_order, 3u);

  // Whatever the arrival order, the emitted pairs' stamps increase on both sides.
  std::int64_t last_l = 0, last_r = 0;
  const std::int64_t base = 200 * kMs;
  const std::int64_t arrivals[][2] = {{0, 3},  {1, 2},  {1, 40},  {0, 30},  {0, 70}, {1, 66},
                                      {1, 99}, {0, 50}, {0, 101}, {1, 130}, {0, 133}};
  int pairs = 0;
  for (const auto& a : arrivals) {
    const Side s = a[0] == 0 ? Side::left : Side::right;
    if (p.offer(s, base + a[1] * kMs) != Offer::paired) continue;
    ++pairs;
    EXPECT_GT(p.left_stamp_ns(), last_l);
    EXPECT_GT(p.right_stamp_ns(), last_r);
    EXPECT_LE(std::abs(p.left_stamp_ns() - p.right_stamp_ns()), p.max_skew_ns());
    last_l = p.left_stamp_ns();
    last_r = p.right_stamp_ns();
  }
  EXPECT_GE(pairs, 3);
  EXPECT_THROW(StereoPairer(-1), std::invalid_argument);
}

TEST(SplitSideBySide, CopiesEachHalfAndChecksTheBuffers) {
  cv::Mat frame(4, 6, CV_8UC3);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 6; ++x) frame.at<cv::Vec3b>(y, x) = cv::Vec3b(x, y, x < 3 ? 1 : 2);
  cv::Mat l(4, 3, CV_8UC3), r(4, 3, CV_8UC3);
  split_side_by_side(frame, l, r);
  EXPECT_EQ(l.at<cv::Vec3b>(2, 1), cv::Vec3b(1, 2, 1));
  EXPECT_EQ(r.at<cv::Vec3b>(3, 0), cv::Vec3b(3, 3, 2));
  split_side_by_side(frame, l, r, true);
  EXPECT_EQ(l.at<cv::Vec3b>(0, 2), cv::Vec3b(5, 0, 2));
  EXPECT_EQ(r.at<cv::Vec3b>(0, 2), cv::Vec3b(2, 0, 1));
  cv::Mat wrong(4, 6, CV_8UC3);
  EXPECT_THROW(split_side_by_side(frame, wrong, r), std::invalid_argument);
  EXPECT_THROW(split_side_by_side(cv::Mat(4, 5, CV_8UC3), l, r), std::invalid_argument);
}

FakeDevice::Options fake(const char* path, int fd_base, std::uint8_t salt, int width = 320) {
  FakeDevice::Options o;
  o.path = path;
  o.fd_base = fd_base;
  o.salt = salt;
  o.sizes = {{static_cast<std::uint32_t>(width), 240}};
  return o;
}

StereoConfig stereo_config() {
  StereoConfig c;
  c.left_path = "/dev/video0";
  c.right_path = "/dev/video2";
  c.width = 320;
  c.height = 240;
  c.fps = 30;
  return c;
}

::testing::AssertionResult shows(const cv::Mat& img, const FakeDevice& dev, std::uint32_t seq,
                                 int x0 = 0) {
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x)
      for (int c = 0; c < 3; ++c)
        if (img.at<cv::Vec3b>(y, x)[c] != dev.sample(seq, x + x0, y, c))
          return ::testing::AssertionFailure()
                 << "pixel (" << x << ", " << y << ") is not frame " << seq << " of " << dev.path();
  return ::testing::AssertionSuccess();
}

struct TwoCameras {
  FakeDevice left{fake("/dev/video0", 100, 0)};
  FakeDevice right{fake("/dev/video2", 2000, 77)};
  FakeDevices io{{&left, &right}};
  std::int64_t clock_ns = 0;
  StereoCapture cap{stereo_config(), io, [this] { return clock_ns; }};
  StereoPair pair;
  TwoCameras() { cap.prepare(pair); }
};

TEST(StereoCapture, PairsTwoCamerasByTimestampIntoBgrImages) {
  TwoCameras t;
  std::string why;
  ASSERT_TRUE(t.cap.open(0, &why)) << why;
  EXPECT_EQ(t.cap.pairer().max_skew_ns(), 500'000'000 / 30) << "default: half a frame";
  EXPECT_FALSE(t.cap.poll_pair(10, t.pair));

  ASSERT_TRUE(t.left.deliver(0, 1000 * kMs));
  EXPECT_FALSE(t.cap.poll_pair(10, t.pair)) << "the right frame is missing";
  ASSERT_TRUE(t.right.deliver(0, 1004 * kMs));
  ASSERT_TRUE(t.cap.poll_pair(10, t.pair));
  EXPECT_EQ(t.pair.seq, 1u);
  EXPECT_EQ(t.pair.left_stamp_ns, 1000 * kMs);
  EXPECT_EQ(t.pair.right_stamp_ns, 1004 * kMs);
  EXPECT_EQ(t.pair.left.type(), CV_8UC3);
  EXPECT_TRUE(shows(t.pair.left, t.left, 0));
  EXPECT_TRUE(shows(t.pair.right, t.right, 0));

  // 20 ms apart (> 16.7): the older left frame is dropped, the right one waits for the next.
  ASSERT_TRUE(t.left.deliver(1, 1033 * kMs));
  ASSERT_TRUE(t.right.deliver(1, 1053 * kMs));
  EXPECT_FALSE(t.cap.poll_pair(10, t.pair));
  EXPECT_EQ(t.cap.pairer().stats().dropped_left, 1u);
  ASSERT_TRUE(t.left.deliver(2, 1066 * kMs));
  ASSERT_TRUE(t.cap.poll_pair(10, t.pair));
  EXPECT_EQ(t.pair.seq, 2u);
  EXPECT_EQ(t.pair.left_stamp_ns, 1066 * kMs);
  EXPECT_EQ(t.pair.right_stamp_ns, 1053 * kMs);
  EXPECT_TRUE(shows(t.pair.left, t.left, 2));
  EXPECT_TRUE(shows(t.pair.right, t.right, 1)) << "the waiting frame, not a later copy";

  // Both queued several frames deep: pairs come out in order, one per call.
  for (std::uint32_t i = 0; i < 3; ++i) {
    ASSERT_TRUE(t.left.deliver(3 + i, (1100 + 33 * i) * kMs));
    ASSERT_TRUE(t.right.deliver(2 + i, (1102 + 33 * i) * kMs));
  }
  for (std::uint32_t i = 0; i < 3; ++i) {
    ASSERT_TRUE(t.cap.poll_pair(10, t.pair)) << i;
    EXPECT_EQ(t.pair.left_stamp_ns, (1100 + 33 * i) * kMs);
    EXPECT_EQ(t.pair.right_stamp_ns, (1102 + 33 * i) * kMs);
    EXPECT_TRUE(shows(t.pair.right, t.right, 2 + i));
  }
  EXPECT_EQ(t.cap.pairs(), 5u);
}

TEST(StereoCapture, OneCameraLostKeepsTheOtherDrainedAndPairsAgainAfterReopen) {
  TwoCameras t;
  ASSERT_TRUE(t.cap.open(0));
  t.right.unplug(true);
  for (std::uint32_t i = 0; i < 8; ++i) {  // more frames than buffers: still drained
    ASSERT_TRUE(t.left.deliver(i, (100 + 33 * i) * kMs)) << i;
    EXPECT_FALSE(t.cap.poll_pair(10, t.pair));
  }
  EXPECT_FALSE(t.cap.streaming());
  EXPECT_EQ(t.cap.device(1).state(), CaptureState::lost);
  EXPECT_EQ(t.cap.device(0).stats().frames, 8u);

  const std::int64_t min = stereo_config().min_backoff_ns;
  EXPECT_FALSE(t.cap.maintain(0));
  t.right.replug();
  EXPECT_TRUE(t.cap.maintain(min));
  EXPECT_TRUE(t.cap.streaming());
  ASSERT_TRUE(t.right.deliver(0, (100 + 33 * 8) * kMs));
  ASSERT_TRUE(t.left.deliver(8, (100 + 33 * 8 + 2) * kMs));
  ASSERT_TRUE(t.cap.poll_pair(10, t.pair));
  EXPECT_TRUE(shows(t.pair.left, t.left, 8));
  EXPECT_TRUE(shows(t.pair.right, t.right, 0));
}

TEST(StereoCapture, SplitsOneSideBySideDevice) {
  FakeDevice dev(fake("/dev/video0", 100, 5, 640));
  StereoConfig c = stereo_config();
  c.layout = StereoLayout::side_by_side;
  c.right_path.clear();
  StereoCapture cap(c, dev);
  EXPECT_EQ(cap.device_count(), 1);
  StereoPair pair;
  cap.prepare(pair);
  std::string why;
  ASSERT_TRUE(cap.open(0, &why)) << why;
  EXPECT_EQ(dev.format().width, 640u) << "asks for both views' width";
  ASSERT_TRUE(dev.deliver(3, 500 * kMs));
  ASSERT_TRUE(cap.poll_pair(10, pair));
  EXPECT_EQ(pair.left.cols, 320);
  EXPECT_TRUE(shows(pair.left, dev, 3, 0));
  EXPECT_TRUE(shows(pair.right, dev, 3, 320));
  EXPECT_EQ(pair.left_stamp_ns, 500 * kMs);
  EXPECT_EQ(pair.right_stamp_ns, 500 * kMs);
  EXPECT_EQ(pair.seq, 1u);
}

TEST(StereoCapture, RejectsBadConfigurationNamingIt) {
  FakeDevice dev({});
  auto rejects = [&](StereoConfig c, const char* name) {
    try {
      StereoCapture cap(c, dev);
      ADD_FAILURE() << name << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    }
  };
  StereoConfig c = stereo_config();
  c.right_path.clear();
  rejects(c, "right_path");
  c = stereo_config();
  c.right_path = c.left_path;
  rejects(c, "right_path");
  c = stereo_config();
  c.max_skew_ns = -1;
  rejects(c, "max_skew_ns");
  c = stereo_config();
  c.buffers = 0;
  rejects(c, "buffers");
}

TEST(StereoCapture, PollPairDoesNotAllocate) {
  ASSERT_EQ(probe_news(), 2) << "the allocation counter does not count";
  TwoCameras t;
  ASSERT_TRUE(t.cap.open(0));
  long news = 0, mallocs = 0;
  int pairs = 0;
  for (std::uint32_t i = 0; i < 12; ++i) {
    ASSERT_TRUE(t.left.deliver(i, (100 + 33 * i) * kMs));
    // Every third right frame is late by 25 ms: the left one is dropped then.
    ASSERT_TRUE(t.right.deliver(i, (100 + 33 * i + (i % 3 == 2 ? 25 : 3)) * kMs));
    bool got = false;
    const Allocations a = count_allocations([&] { got = t.cap.poll_pair(10, t.pair); });
    pairs += got;
    news += a.news;
    mallocs += a.mallocs > 0 ? a.mallocs : 0;
  }
  EXPECT_EQ(news, 0);
  EXPECT_EQ(mallocs, 0);
  EXPECT_GE(pairs, 8);
  EXPECT_GE(t.cap.pairer().stats().dropped_left, 1u);
}

}  // namespace
