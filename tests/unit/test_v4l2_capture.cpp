// Capture against a fake V4L2 device that keeps the real drivers' rules (fake_v4l2_device.hpp):
// opening and streaming, the format and capability errors, ENOSPC on STREAMON, EAGAIN, EINTR,
// sequence gaps, timestamps, unplug and reopen with backoff, and no allocation per frame. One
// test runs against a real device ($NEARFAR_V4L2_DEVICE: vivid in the QEMU guest) through
// libv4l2, and skips visibly elsewhere.
#include "drivers/v4l2/v4l2_capture.hpp"

#include <gtest/gtest.h>

#include <fcntl.h>

#include <cstdlib>
#include <string>

#include "drivers/v4l2/libv4l2_io.hpp"
#include "fake_v4l2_device.hpp"

#include "alloc_probe.hpp"

namespace {

using namespace nearfar::drivers::v4l2;
using nearfar::test::FakeDevice;

constexpr std::int64_t kMs = 1'000'000;

CaptureConfig config(PixelFormat f = PixelFormat::bgr24, int w = 640, int h = 360) {
  CaptureConfig c;
  c.path = "/dev/video0";
  c.width = w;
  c.height = h;
  c.format = f;
  return c;
}

struct Rig {
  explicit Rig(FakeDevice::Options o = {}, CaptureConfig c = config())
      : dev(std::move(o)), cap(std::move(c), dev, [this] { return clock_ns; }) {
    cap.prepare(frame);
  }
  std::int64_t clock_ns = 5'000 * kMs;
  FakeDevice dev;
  Capture cap;
  Frame frame;
};

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

// Every pixel of the image is frame `seq` of the device's pattern.
::testing::AssertionResult is_frame(const cv::Mat& img, const FakeDevice& dev, std::uint32_t seq) {
  for (int y = 0; y < img.rows; ++y) {
    const std::uint8_t* p = img.ptr<std::uint8_t>(y);
    for (int x = 0; x < img.cols; ++x) {
      for (int c = 0; c < img.channels(); ++c) {
        const std::uint8_t want = dev.sample(seq, x, y, c);
        if (p[x * img.channels() + c] != want)
          return ::testing::AssertionFailure()
                 << "pixel (" << x << ", " << y << ") channel " << c << " is "
                 << int(p[x * img.channels() + c]) << ", frame " << seq << " has " << int(want);
      }
    }
  }
  return ::testing::AssertionSuccess();
}

TEST(FakeV4l2Device, FailsQbufWhenARecoveryStepIsSkippedAsRealDriversDo) {
  FakeDevice dev({});
  const int a = dev.open("/dev/video0", O_RDWR | O_NONBLOCK);
  ASSERT_GE(a, 0);
  v4l2_requestbuffers req{};
  req.count = 4;
  req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  req.memory = V4L2_MEMORY_MMAP;
  ASSERT_EQ(dev.ioctl(a, VIDIOC_REQBUFS, &req), 0);
  v4l2_buffer b{};
  b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  b.memory = V4L2_MEMORY_MMAP;
  ASSERT_EQ(dev.ioctl(a, VIDIOC_QUERYBUF, &b), 0);
  void* p = dev.mmap(b.length, PROT_READ | PROT_WRITE, MAP_SHARED, a, b.m.offset);
  ASSERT_NE(p, MAP_FAILED);
  EXPECT_EQ(dev.ioctl(a, VIDIOC_QBUF, &b), 0);
  EXPECT_EQ(dev.ioctl(a, VIDIOC_QBUF, &b), -1) << "queued twice";
  EXPECT_EQ(errno, EINVAL);
  EXPECT_EQ(dev.ioctl(a, VIDIOC_REQBUFS, &req), -1) << "REQBUFS with a buffer still mapped";
  EXPECT_EQ(errno, EBUSY);

  dev.unplug(true);
  EXPECT_EQ(dev.ioctl(a, VIDIOC_QBUF, &b), -1);
  EXPECT_EQ(errno, ENODEV);
  EXPECT_EQ(dev.open("/dev/video0", O_RDWR), -1);
  EXPECT_EQ(errno, ENOENT);
  dev.replug();
  const int c = dev.open("/dev/video0", O_RDWR | O_NONBLOCK);
  ASSERT_GE(c, 0);
  b.index = 0;
  EXPECT_EQ(dev.ioctl(c, VIDIOC_QBUF, &b), -1) << "QBUF on a new descriptor without REQBUFS";
  EXPECT_EQ(errno, EINVAL);
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  EXPECT_EQ(dev.ioctl(c, VIDIOC_STREAMON, &type), -1) << "STREAMON without buffers";
  EXPECT_EQ(dev.ioctl(a, VIDIOC_QUERYCAP, &req), -1) << "the old descriptor stays dead";
  EXPECT_EQ(errno, ENODEV);
  EXPECT_EQ(dev.munmap(p, b.length), 0);
  EXPECT_EQ(dev.close(a), 0);
  EXPECT_EQ(dev.close(c), 0);
}

TEST(V4l2Capture, RejectsBadConfigurationNamingIt) {
  FakeDevice dev({});
  auto rejects = [&](CaptureConfig c, const char* name) {
    try {
      Capture cap(std::move(c), dev);
      ADD_FAILURE() << name << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_TRUE(contains(e.what(), name)) << e.what();
    }
  };
  CaptureConfig c = config();
  c.path.clear();
  rejects(c, "path");
  c = config(PixelFormat::gray, 0, 360);
  rejects(c, "width");
  c = config();
  c.fps = 0;
  rejects(c, "fps");
  c = config();
  c.buffers = 1;
  rejects(c, "buffers");
  c = config();
  c.min_backoff_ns = 3 * c.max_backoff_ns;
  rejects(c, "backoff");
}

TEST(V4l2Capture, OpensStreamsAndCopiesFramesThroughPaddedLines) {
  FakeDevice::Options o;
  o.row_padding = 64;  // bytesperline > 3 * width: a copy that ignores it shears the image
  Rig r(o);
  std::string why;
  ASSERT_TRUE(r.cap.open(r.clock_ns, &why)) << why;
  EXPECT_EQ(r.cap.state(), CaptureState::streaming);
  EXPECT_TRUE(r.dev.streaming());
  EXPECT_TRUE(r.dev.last_open_flags & O_NONBLOCK) << "a blocking DQBUF hangs on unplug";
  EXPECT_EQ(r.dev.buffers(), 4);
  EXPECT_EQ(r.dev.queued(), 4);
  EXPECT_EQ(r.dev.parm_denominator, 30u);
  EXPECT_EQ(r.cap.frame_interval_ns(), 1'000'000'000 / 30);
  EXPECT_EQ(r.cap.device_fourcc(), V4L2_PIX_FMT_BGR24);

  for (std::uint32_t seq = 0; seq < 6; ++seq) {
    const std::int64_t t = 1'000 * kMs + seq * 33'333'000;
    ASSERT_TRUE(r.dev.deliver(seq, t));
    ASSERT_EQ(r.cap.poll_frame(100, r.frame), FrameStatus::frame);
    EXPECT_TRUE(is_frame(r.frame.image, r.dev, seq));
    EXPECT_EQ(r.frame.stamp_ns, t);
    EXPECT_TRUE(r.frame.driver_stamp);
    EXPECT_TRUE(r.frame.start_of_exposure);
    EXPECT_EQ(r.frame.sequence, seq);
    EXPECT_EQ(r.frame.dropped_before, 0u);
    EXPECT_EQ(r.dev.queued(), 4) << "the buffer goes back to the driver at once";
  }
  EXPECT_EQ(r.cap.stats().frames, 6u);
  EXPECT_EQ(r.cap.stats().drops, 0u);
  EXPECT_EQ(r.cap.stats().timestamp_fallbacks, 0u);
  r.cap.close();
  EXPECT_EQ(r.dev.live_mappings(), 0);
  EXPECT_EQ(r.dev.open_fds(), 0);
}

// GREY natively, packed YUV 4:2:2, or (MJPEG-only camera) libv4lconvert's YUV420: the luma.
struct GrayCase {
  std::vector<std::uint32_t> fourccs;
  std::uint32_t delivered;
};
void PrintTo(const GrayCase& g, std::ostream* os) {
  for (std::uint32_t f : g.fourccs) *os << fourcc_name(f) << " ";
  *os << "-> " << fourcc_name(g.delivered);
}
class V4l2CaptureGray : public ::testing::TestWithParam<GrayCase> {};

TEST_P(V4l2CaptureGray, TakesTheLumaOfWhatTheDriverOffers) {
  FakeDevice::Options o;
  o.fourccs = GetParam().fourccs;
  o.row_padding = 32;
  Rig r(o, config(PixelFormat::gray));
  std::string why;
  ASSERT_TRUE(r.cap.open(0, &why)) << why;
  EXPECT_EQ(r.cap.device_fourcc(), GetParam().delivered) << fourcc_name(r.cap.device_fourcc());
  ASSERT_TRUE(r.dev.deliver(9, 70 * kMs));
  ASSERT_EQ(r.cap.poll_frame(10, r.frame), FrameStatus::frame);
  EXPECT_EQ(r.frame.image.type(), CV_8UC1);
  EXPECT_TRUE(is_frame(r.frame.image, r.dev, 9));
}

INSTANTIATE_TEST_SUITE_P(
    Formats, V4l2CaptureGray,
    ::testing::Values(GrayCase{{V4L2_PIX_FMT_BGR24, V4L2_PIX_FMT_GREY}, V4L2_PIX_FMT_GREY},
                      GrayCase{{V4L2_PIX_FMT_YUYV}, V4L2_PIX_FMT_YUYV},
                      GrayCase{{V4L2_PIX_FMT_UYVY}, V4L2_PIX_FMT_UYVY},
                      GrayCase{{V4L2_PIX_FMT_MJPEG, V4L2_PIX_FMT_YUV420}, V4L2_PIX_FMT_YUV420}));

TEST(V4l2Capture, ASizeTheDriverChangesIsAnErrorNamingBoth) {
  FakeDevice::Options o;
  o.sizes = {{640, 480}, {320, 240}};
  Rig r(o);
  std::string why;
  EXPECT_FALSE(r.cap.open(0, &why));
  EXPECT_TRUE(contains(why, "/dev/video0")) << why;
  EXPECT_TRUE(contains(why, "640x360")) << why;
  EXPECT_TRUE(contains(why, "640x480")) << why;
  EXPECT_EQ(why, r.cap.last_error());
  EXPECT_EQ(r.cap.state(), CaptureState::closed);
  EXPECT_EQ(r.dev.open_fds(), 0) << "a failed open leaves nothing open";
  EXPECT_EQ(r.cap.stats().open_failures, 1u);
}

TEST(V4l2Capture, APixelFormatTheDriverChangesIsAnErrorNamingBoth) {
  FakeDevice::Options o;
  o.fourccs = {V4L2_PIX_FMT_YUYV};  // as if libv4l2 could not convert
  Rig r(o);
  std::string why;
  EXPECT_FALSE(r.cap.open(0, &why));
  EXPECT_TRUE(contains(why, "BGR3")) << why;
  EXPECT_TRUE(contains(why, "YUYV")) << why;
}

TEST(V4l2Capture, AMissingCapabilityNamesTheDeviceAndTheCapability) {
  {
    FakeDevice::Options o;
    o.caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_READWRITE;
    Rig r(o);
    std::string why;
    EXPECT_FALSE(r.cap.open(0, &why));
    EXPECT_TRUE(contains(why, "/dev/video0")) << why;
    EXPECT_TRUE(contains(why, "V4L2_CAP_STREAMING")) << why;
  }
  {
    FakeDevice::Options o;
    o.caps = V4L2_CAP_META_CAPTURE | V4L2_CAP_STREAMING;  // a UVC camera's second node
    Rig r(o);
    std::string why;
    EXPECT_FALSE(r.cap.open(0, &why));
    EXPECT_TRUE(contains(why, "V4L2_CAP_VIDEO_CAPTURE")) << why;
    EXPECT_TRUE(contains(why, "metadata")) << why;
    EXPECT_EQ(r.dev.reqbufs_calls, 0);
  }
}

TEST(V4l2Capture, EnospcOnStreamonExplainsUsbBandwidthAndIsRetried) {
  Rig r;
  r.dev.streamon_errno = ENOSPC;
  std::string why;
  EXPECT_FALSE(r.cap.open(0, &why));
  EXPECT_TRUE(contains(why, "VIDIOC_STREAMON")) << why;
  EXPECT_TRUE(contains(why, "No space left on device")) << why;
  EXPECT_TRUE(contains(why, "USB")) << why;
  EXPECT_TRUE(contains(why, "bandwidth")) << why;
  EXPECT_TRUE(contains(why, "side-by-side")) << why;
  EXPECT_EQ(r.cap.stats().last_errno, ENOSPC);
  EXPECT_EQ(r.dev.live_mappings(), 0);
  EXPECT_EQ(r.dev.open_fds(), 0);

  const std::int64_t min = r.cap.config().min_backoff_ns;
  EXPECT_FALSE(r.cap.maintain(min - 1));
  EXPECT_TRUE(r.cap.maintain(min));  // the bus has room now (the other camera went away)
  ASSERT_TRUE(r.dev.deliver(0, 10 * kMs));
  EXPECT_EQ(r.cap.poll_frame(0, r.frame), FrameStatus::frame);
}

TEST(V4l2Capture, NothingReadyIsNoneNotALoss) {
  Rig r;
  ASSERT_TRUE(r.cap.open(0));
  EXPECT_EQ(r.cap.poll_frame(20, r.frame), FrameStatus::none);
  EXPECT_EQ(r.cap.stats().timeouts, 1u);
  EXPECT_EQ(r.dev.last_poll_timeout_ms, 20);
  r.dev.spurious_ready = 1;  // POLLIN, then DQBUF says EAGAIN
  EXPECT_EQ(r.cap.poll_frame(20, r.frame), FrameStatus::none);
  EXPECT_EQ(r.cap.stats().would_block, 1u);
  EXPECT_EQ(r.cap.state(), CaptureState::streaming);

  // A signal during the wait: the wait goes on with the time left, and the frame comes.
  ASSERT_TRUE(r.dev.deliver(0, 10 * kMs));
  r.dev.eintr_polls = 2;
  EXPECT_EQ(r.cap.poll_frame(20, r.frame), FrameStatus::frame);
  EXPECT_EQ(r.cap.stats().interrupted, 2u);
  EXPECT_EQ(r.cap.stats().losses, 0u);

  EXPECT_THROW(r.cap.poll_frame(-1, r.frame), std::invalid_argument);
  Frame unprepared;
  EXPECT_THROW(r.cap.poll_frame(0, unprepared), std::invalid_argument);
}

TEST(V4l2Capture, SequenceGapsAreCountedAsDrops) {
  Rig r;
  ASSERT_TRUE(r.cap.open(0));
  const std::uint32_t seqs[] = {0, 1, 4, 5};
  const std::uint32_t gaps[] = {0, 0, 2, 0};
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(r.dev.deliver(seqs[i], (i + 1) * 33 * kMs));
    ASSERT_EQ(r.cap.poll_frame(0, r.frame), FrameStatus::frame);
    EXPECT_EQ(r.frame.dropped_before, gaps[i]) << "seq " << seqs[i];
  }
  EXPECT_EQ(r.cap.stats().drops, 2u);

  // The reader falls behind: four buffers fill, the fifth frame finds none and is lost.
  for (std::uint32_t s = 6; s < 10; ++s) ASSERT_TRUE(r.dev.deliver(s, s * 33 * kMs));
  EXPECT_FALSE(r.dev.deliver(10, 330 * kMs));
  for (int i = 0; i < 4; ++i) ASSERT_EQ(r.cap.poll_frame(0, r.frame), FrameStatus::frame);
  ASSERT_TRUE(r.dev.deliver(11, 363 * kMs));
  ASSERT_EQ(r.cap.poll_frame(0, r.frame), FrameStatus::frame);
  EXPECT_EQ(r.frame.dropped_before, 1u);
  EXPECT_EQ(r.cap.stats().drops, 3u);
  EXPECT_EQ(r.cap.stats().frames, 9u);
}

TEST(V4l2Capture, StampsWithoutTheMonotonicFlagComeFromNow) {
  Rig r;
  ASSERT_TRUE(r.cap.open(0));
  r.clock_ns = 777 * kMs;
  ASSERT_TRUE(r.dev.deliver(0, 5 * kMs, V4L2_BUF_FLAG_TIMESTAMP_COPY));
  ASSERT_EQ(r.cap.poll_frame(0, r.frame), FrameStatus::frame);
  EXPECT_EQ(r.frame.stamp_ns, 777 * kMs);
  EXPECT_FALSE(r.frame.driver_stamp);
  ASSERT_TRUE(r.dev.deliver(1, 6 * kMs, V4L2_BUF_FLAG_TIMESTAMP_UNKNOWN));
  ASSERT_EQ(r.cap.poll_frame(0, r.frame), FrameStatus::frame);
  EXPECT_EQ(r.frame.stamp_ns, 777 * kMs);
  EXPECT_EQ(r.cap.stats().timestamp_fallbacks, 2u);
  // Monotonic, stamped at the end of exposure.
  ASSERT_TRUE(r.dev.deliver(2, 40 * kMs, V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC));
  ASSERT_EQ(r.cap.poll_frame(0, r.frame), FrameStatus::frame);
  EXPECT_EQ(r.frame.stamp_ns, 40 * kMs);
  EXPECT_TRUE(r.frame.driver_stamp);
  EXPECT_FALSE(r.frame.start_of_exposure);
  EXPECT_EQ(r.cap.stats().timestamp_fallbacks, 2u);
}

TEST(V4l2Capture, CorruptOrShortFramesAreRequeuedNotDelivered) {
  Rig r;
  ASSERT_TRUE(r.cap.open(0));
  ASSERT_TRUE(r.dev.deliver(0, kMs, FakeDevice::kStampFlags | V4L2_BUF_FLAG_ERROR));
  EXPECT_EQ(r.cap.poll_frame(0, r.frame), FrameStatus::none);
  ASSERT_TRUE(r.dev.deliver(1, 2 * kMs, FakeDevice::kStampFlags, 1000));
  EXPECT_EQ(r.cap.poll_frame(0, r.frame), FrameStatus::none);
  EXPECT_EQ(r.cap.stats().bad_frames, 2u);
  EXPECT_EQ(r.cap.stats().frames, 0u);
  EXPECT_EQ(r.dev.queued(), 4);
}

// The reopen sequence after a loss: backoff from the first maintain(), doubling while the node
// is absent, reset on success; every step redone (the fake fails QBUF otherwise).
void unplug_and_recover(bool poll_reports_error, const char* lost_in) {
  Rig r;
  ASSERT_TRUE(r.cap.open(0));
  ASSERT_TRUE(r.dev.deliver(0, kMs));
  ASSERT_EQ(r.cap.poll_frame(0, r.frame), FrameStatus::frame);

  r.dev.unplug(poll_reports_error);
  EXPECT_EQ(r.cap.poll_frame(10, r.frame), FrameStatus::lost);
  EXPECT_EQ(r.cap.state(), CaptureState::lost);
  EXPECT_STREQ(r.cap.lost_in(), lost_in);
  EXPECT_EQ(r.cap.stats().last_errno, ENODEV);
  EXPECT_EQ(r.cap.stats().losses, 1u);
  EXPECT_GE(r.dev.streamoff_calls, 1) << "STREAMOFF is tried even on a dead device";
  EXPECT_EQ(r.dev.live_mappings(), 0) << "every buffer unmapped";
  EXPECT_EQ(r.dev.open_fds(), 0) << "the descriptor closed";
  EXPECT_EQ(r.cap.poll_frame(10, r.frame), FrameStatus::not_streaming);

  const std::int64_t min = r.cap.config().min_backoff_ns;
  const std::int64_t t0 = 50 * kMs;
  EXPECT_FALSE(r.cap.maintain(t0));  // the backoff starts here
  const int opens = r.dev.opens;
  EXPECT_FALSE(r.cap.maintain(t0 + min - 1));
  EXPECT_EQ(r.dev.opens, opens) << "no attempt before the backoff";
  EXPECT_FALSE(r.cap.maintain(t0 + min));  // still unplugged: ENOENT
  EXPECT_EQ(r.cap.stats().last_errno, ENOENT);
  EXPECT_FALSE(r.cap.maintain(t0 + min + 2 * min - 1)) << "the backoff doubles";
  r.dev.replug();
  EXPECT_TRUE(r.cap.maintain(t0 + 3 * min));
  EXPECT_EQ(r.cap.backoff_ns(), min) << "reset by the success";
  EXPECT_EQ(r.cap.stats().reopens, 1u);
  EXPECT_EQ(r.dev.reqbufs_calls, 2) << "REQBUFS redone on the new descriptor";
  EXPECT_EQ(r.dev.qbuf_failures, 0);
  EXPECT_EQ(r.dev.queued(), 4);

  for (std::uint32_t s = 0; s < 3; ++s) {  // STREAMON restarted the sequence: no drops
    ASSERT_TRUE(r.dev.deliver(s, (100 + s) * kMs));
    ASSERT_EQ(r.cap.poll_frame(0, r.frame), FrameStatus::frame);
    EXPECT_TRUE(is_frame(r.frame.image, r.dev, s));
  }
  EXPECT_EQ(r.cap.stats().drops, 0u);
}

TEST(V4l2Capture, UnplugSeenByDqbufIsALossAndTheDeviceComesBack) {
  unplug_and_recover(false, "VIDIOC_DQBUF");
}

TEST(V4l2Capture, UnplugSeenByPollIsALossAndTheDeviceComesBack) {
  unplug_and_recover(true, "poll (POLLERR)");
}

TEST(V4l2Capture, PollFrameDoesNotAllocate) {
  ASSERT_EQ(probe_news(), 2) << "the allocation counter does not count";
  Rig r;
  ASSERT_TRUE(r.cap.open(0));
  long news = 0, mallocs = 0;
  auto count = [&](FrameStatus want) {
    FrameStatus got{};
    const Allocations a = count_allocations([&] { got = r.cap.poll_frame(5, r.frame); });
    EXPECT_EQ(got, want);
    news += a.news;
    mallocs += a.mallocs > 0 ? a.mallocs : 0;
  };
  for (std::uint32_t s = 0; s < 20; ++s) {
    ASSERT_TRUE(r.dev.deliver(s * 2, (s + 1) * 33 * kMs));  // every other one: drops too
    count(FrameStatus::frame);
  }
  count(FrameStatus::none);
  r.dev.spurious_ready = 1;
  count(FrameStatus::none);
  r.dev.eintr_polls = 1;
  ASSERT_TRUE(r.dev.deliver(99, 999 * kMs, V4L2_BUF_FLAG_TIMESTAMP_COPY));
  count(FrameStatus::frame);
  r.dev.unplug(false);
  count(FrameStatus::lost);
  EXPECT_EQ(news, 0);
  EXPECT_EQ(mallocs, 0);
  EXPECT_EQ(r.cap.stats().frames, 21u);
}

// libv4l2 on this machine, whatever it has: no node, and a node that is no camera.
TEST(V4l2Capture, LibV4l2ReportsAMissingNodeAndANodeThatIsNoCamera) {
  LibV4l2Io io;
  CaptureConfig c = config();
  c.path = "/dev/nearfar-no-such-video";
  Capture missing(c, io);
  std::string why;
  EXPECT_FALSE(missing.open(0, &why));
  EXPECT_EQ(missing.stats().last_errno, ENOENT) << why;
  EXPECT_TRUE(contains(why, c.path)) << why;
  c.path = "/dev/null";
  Capture not_a_camera(c, io);
  EXPECT_FALSE(not_a_camera.open(0, &why));
  EXPECT_TRUE(contains(why, "/dev/null")) << why;
  EXPECT_NE(not_a_camera.stats().last_errno, 0) << why;
  EXPECT_EQ(not_a_camera.state(), CaptureState::closed);
}

// A real camera through libv4l2 (vivid in the tests/kernel QEMU guest).
TEST(V4l2Capture, RealDeviceDeliversMonotonicStampedFrames) {
  const char* path = std::getenv("NEARFAR_V4L2_DEVICE");
  if (!path || !*path)
    GTEST_SKIP() << "no V4L2 device (set NEARFAR_V4L2_DEVICE; runs in the tests/kernel QEMU "
                    "guest against vivid)";
  LibV4l2Io io;
  for (PixelFormat f : {PixelFormat::gray, PixelFormat::bgr24}) {
    SCOPED_TRACE(f == PixelFormat::gray ? "GRAY" : "BGR24");
    CaptureConfig c = config(f);
    c.path = path;
    Capture cap(c, io);
    Frame frame;
    cap.prepare(frame);
    std::string why;
    ASSERT_TRUE(cap.open(monotonic_now_ns(), &why)) << why;
    std::int64_t last = 0;
    int got = 0;
    for (int i = 0; i < 100 && got < 10; ++i) {
      const FrameStatus st = cap.poll_frame(1000, frame);
      ASSERT_NE(st, FrameStatus::lost) << cap.lost_in() << ": errno " << cap.stats().last_errno;
      if (st != FrameStatus::frame) continue;
      const std::int64_t now = monotonic_now_ns();
      EXPECT_GT(frame.stamp_ns, last) << "frame " << got;
      // vivid stamps each frame by its own schedule, up to a frame interval ahead of the
      // dequeue (the guest's emulated CPU delivers late); a real camera's stamp is in the past.
      EXPECT_LE(frame.stamp_ns, now + 2 * cap.frame_interval_ns());
      EXPECT_LT(now - frame.stamp_ns, 2'000'000'000) << "not on CLOCK_MONOTONIC?";
      last = frame.stamp_ns;
      ++got;
    }
    EXPECT_EQ(got, 10) << "device fourcc " << fourcc_name(cap.device_fourcc());
    double lo = 0, hi = 0;
    cv::minMaxLoc(frame.image.reshape(1), &lo, &hi);
    EXPECT_LT(lo, hi) << "a constant image";
    EXPECT_EQ(cap.stats().timestamp_fallbacks, 0u);
    std::printf("%s: %s via %s, %d frames, interval %lld ns, drops %llu\n", path,
                f == PixelFormat::gray ? "GRAY" : "BGR24", fourcc_name(cap.device_fourcc()).c_str(),
                got, static_cast<long long>(cap.frame_interval_ns()),
                static_cast<unsigned long long>(cap.stats().drops));
    cap.close();
  }
}

}  // namespace
