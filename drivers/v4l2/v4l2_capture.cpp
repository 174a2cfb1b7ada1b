#include "drivers/v4l2/v4l2_capture.hpp"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/mman.h>
#include <time.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace nearfar::drivers::v4l2 {
namespace {

constexpr std::uint32_t kCaptureType = V4L2_BUF_TYPE_VIDEO_CAPTURE;

// Where the output's samples lie in a delivered format: BGR24 as it is for bgr24; for gray,
// GREY, the Y plane that comes first in a planar YUV format, or every other byte of YUV 4:2:2.
struct Layout {
  bool ok = false;
  bool direct = true;  // lines copy as they are
  int step = 1, offset = 0;
};

Layout layout_of(std::uint32_t fourcc, bool gray) {
  if (!gray) return fourcc == V4L2_PIX_FMT_BGR24 ? Layout{true, true, 3, 0} : Layout{};
  switch (fourcc) {
    case V4L2_PIX_FMT_GREY:
    case V4L2_PIX_FMT_YUV420:
    case V4L2_PIX_FMT_YVU420:
    case V4L2_PIX_FMT_NV12:
    case V4L2_PIX_FMT_NV21:
    case V4L2_PIX_FMT_NV16:
    case V4L2_PIX_FMT_YUV422P:
      return {true, true, 1, 0};
    case V4L2_PIX_FMT_YUYV:
    case V4L2_PIX_FMT_YVYU:
      return {true, false, 2, 0};
    case V4L2_PIX_FMT_UYVY:
    case V4L2_PIX_FMT_VYUY:
      return {true, false, 2, 1};
    default:
      return {};
  }
}

std::string size_text(std::uint32_t w, std::uint32_t h) {
  return std::to_string(w) + "x" + std::to_string(h);
}

int ms_until(std::int64_t deadline_ns, std::int64_t now_ns) {
  const std::int64_t left = deadline_ns - now_ns;
  return left <= 0 ? 0 : static_cast<int>((left + 999'999) / 1'000'000);
}

}  // namespace

std::int64_t monotonic_now_ns() {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

std::string fourcc_name(std::uint32_t fourcc) {
  std::string s(4, '?');
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((fourcc >> (8 * i)) & 0xff);
    if (c >= 0x20 && c < 0x7f) s[static_cast<std::size_t>(i)] = c;
  }
  return s;
}

Capture::Capture(CaptureConfig config, Io& io, NowFn now)
    : cfg_(std::move(config)), io_(io), now_(std::move(now)) {
  const std::string who = "v4l2 capture " + cfg_.path + ": ";
  if (cfg_.path.empty()) throw std::invalid_argument("v4l2 capture: path is empty");
  if (cfg_.width <= 0 || cfg_.height <= 0)
    throw std::invalid_argument(who + "width and height must be > 0");
  if (cfg_.fps <= 0) throw std::invalid_argument(who + "fps must be > 0");
  if (cfg_.buffers < 2 || cfg_.buffers > kMaxBuffers)
    throw std::invalid_argument(who + "buffers must be in [2, " + std::to_string(kMaxBuffers) +
                                "]");
  if (!(cfg_.min_backoff_ns > 0 && cfg_.min_backoff_ns <= cfg_.max_backoff_ns))
    throw std::invalid_argument(who + "backoff needs 0 < min_backoff_ns <= max_backoff_ns");
  if (!now_) throw std::invalid_argument(who + "now must be a callable clock");
  backoff_ns_ = cfg_.min_backoff_ns;
  frame_interval_ns_ = 1'000'000'000 / cfg_.fps;
}

Capture::~Capture() {
  teardown();
}

int Capture::xioctl(unsigned long request, void* arg) {
  int r;
  do {
    r = io_.ioctl(fd_, request, arg);
  } while (r < 0 && errno == EINTR);
  return r;
}

void Capture::prepare(Frame& f) const {
  f.image.create(cfg_.height, cfg_.width, cfg_.format == PixelFormat::gray ? CV_8UC1 : CV_8UC3);
}

void Capture::teardown() {
  if (fd_ >= 0 && streaming_) {
    int type = kCaptureType;
    xioctl(VIDIOC_STREAMOFF, &type);  // fails with ENODEV once unplugged; the rest must go on
  }
  streaming_ = false;
  for (int i = 0; i < n_buffers_; ++i) {
    Buffer& b = buffers_[static_cast<std::size_t>(i)];
    if (b.start) io_.munmap(b.start, b.length);
    b = {};
  }
  n_buffers_ = 0;
  if (fd_ >= 0) io_.close(fd_);
  fd_ = -1;
}

void Capture::close() {
  teardown();
  if (state_ == CaptureState::streaming) state_ = CaptureState::closed;
  retry_ = false;
  arm_ = false;
}

bool Capture::fail(std::int64_t now_ns, const char* step, int err, const std::string& detail,
                   std::string* why) {
  teardown();
  if (state_ == CaptureState::streaming) state_ = CaptureState::closed;
  ++stats_.open_failures;
  if (err != 0) stats_.last_errno = err;
  retry_ = true;
  arm_ = false;
  next_try_ns_ = now_ns + backoff_ns_;
  backoff_ns_ = std::min(backoff_ns_ * 2, cfg_.max_backoff_ns);
  last_error_ = "v4l2 " + cfg_.path + ": " + step + ": ";
  if (err != 0) last_error_ += std::strerror(err);
  if (err != 0 && !detail.empty()) last_error_ += ": ";
  last_error_ += detail;
  if (why) *why = last_error_;
  return false;
}

bool Capture::negotiate_format(std::string& detail, int& err) {
  const bool gray = cfg_.format == PixelFormat::gray;
  const auto w = static_cast<std::uint32_t>(cfg_.width),
             h = static_cast<std::uint32_t>(cfg_.height);
  v4l2_format f{};
  auto set = [&](std::uint32_t fourcc) {
    f = {};
    f.type = kCaptureType;
    f.fmt.pix.width = w;
    f.fmt.pix.height = h;
    f.fmt.pix.pixelformat = fourcc;
    f.fmt.pix.field = V4L2_FIELD_NONE;
    if (xioctl(VIDIOC_S_FMT, &f) == 0) return true;
    err = errno;
    return false;
  };
  if (!set(gray ? V4L2_PIX_FMT_GREY : V4L2_PIX_FMT_BGR24)) return false;
  // libv4lconvert cannot make GREY, but makes YUV420 from everything it decodes (MJPEG, ...).
  if (gray && !layout_of(f.fmt.pix.pixelformat, true).ok && !set(V4L2_PIX_FMT_YUV420)) return false;
  const v4l2_pix_format& p = f.fmt.pix;
  if (p.width != w || p.height != h) {
    detail = "asked for " + size_text(w, h) + ", the driver chose " + size_text(p.width, p.height) +
             "; use a size the camera lists (v4l2-ctl -d " + cfg_.path + " --list-formats-ext)";
    return false;
  }
  const Layout l = layout_of(p.pixelformat, gray);
  if (!l.ok) {
    detail = std::string("asked for ") +
             (gray ? "GREY (or YUV with a luma plane)" : "BGR3 (BGR24, converted by libv4l2)") +
             ", the driver chose " + fourcc_name(p.pixelformat);
    return false;
  }
  const std::size_t row_bytes = static_cast<std::size_t>(w) * static_cast<std::size_t>(l.step);
  CopyPlan plan;
  plan.fourcc = p.pixelformat;
  plan.stride = p.bytesperline != 0 ? p.bytesperline : row_bytes;
  plan.step = l.step;
  plan.offset = l.offset;
  plan.direct = l.direct;
  if (plan.stride < row_bytes) {
    detail = "bytesperline " + std::to_string(p.bytesperline) + " is less than a line of " +
             fourcc_name(p.pixelformat) + " (" + std::to_string(row_bytes) + ")";
    return false;
  }
  plan.needed = plan.stride * (h - 1) + row_bytes;
  plan_ = plan;
  return true;
}

bool Capture::open(std::int64_t now_ns, std::string* why) {
  teardown();
  fd_ = io_.open(cfg_.path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) {
    const int e = errno;  // libv4l2 queries the device in open(): ENOTTY is not a V4L2 node
    return fail(now_ns, "open", e, e == ENOTTY ? "not a V4L2 device" : std::string{}, why);
  }

  v4l2_capability cap{};
  if (xioctl(VIDIOC_QUERYCAP, &cap) < 0) {
    const int e = errno;
    return fail(now_ns, "VIDIOC_QUERYCAP", e, "not a V4L2 device?", why);
  }
  const std::uint32_t caps =
      (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
  const std::string card(reinterpret_cast<const char*>(cap.card),
                         strnlen(reinterpret_cast<const char*>(cap.card), sizeof cap.card));
  if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) {
    std::string d = "'" + card + "' is not a video capture device (V4L2_CAP_VIDEO_CAPTURE missing)";
    if (caps & V4L2_CAP_META_CAPTURE)
      d += "; it is a metadata node, as UVC cameras make beside their video node: use the other";
    else if (caps & V4L2_CAP_VIDEO_CAPTURE_MPLANE)
      d += "; it is multi-planar only, which this driver does not handle";
    return fail(now_ns, "VIDIOC_QUERYCAP", 0, d, why);
  }
  if (!(caps & V4L2_CAP_STREAMING))
    return fail(now_ns, "VIDIOC_QUERYCAP", 0,
                "'" + card + "' cannot stream (V4L2_CAP_STREAMING missing: no mmap buffers)", why);

  std::string detail;
  int err = 0;
  if (!negotiate_format(detail, err)) return fail(now_ns, "VIDIOC_S_FMT", err, detail, why);

  // Best effort: many cameras fix their rate, and a wrong guess costs only the skew default.
  v4l2_streamparm parm{};
  parm.type = kCaptureType;
  parm.parm.capture.timeperframe = {1, static_cast<std::uint32_t>(cfg_.fps)};
  frame_interval_ns_ = 1'000'000'000 / cfg_.fps;
  if (xioctl(VIDIOC_S_PARM, &parm) == 0 && (parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME) &&
      parm.parm.capture.timeperframe.numerator > 0 &&
      parm.parm.capture.timeperframe.denominator > 0)
    frame_interval_ns_ = static_cast<std::int64_t>(parm.parm.capture.timeperframe.numerator) *
                         1'000'000'000 / parm.parm.capture.timeperframe.denominator;

  v4l2_requestbuffers req{};
  req.count = static_cast<std::uint32_t>(cfg_.buffers);
  req.type = kCaptureType;
  req.memory = V4L2_MEMORY_MMAP;
  if (xioctl(VIDIOC_REQBUFS, &req) < 0) return fail(now_ns, "VIDIOC_REQBUFS", errno, {}, why);
  if (req.count < 2 || req.count > static_cast<std::uint32_t>(kMaxBuffers))
    return fail(now_ns, "VIDIOC_REQBUFS", 0,
                "the driver granted " + std::to_string(req.count) + " buffers (2 to " +
                    std::to_string(kMaxBuffers) + " work)",
                why);
  for (std::uint32_t i = 0; i < req.count; ++i) {
    v4l2_buffer b{};
    b.type = kCaptureType;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    if (xioctl(VIDIOC_QUERYBUF, &b) < 0) return fail(now_ns, "VIDIOC_QUERYBUF", errno, {}, why);
    if (b.length < plan_.needed)
      return fail(now_ns, "VIDIOC_QUERYBUF", 0,
                  "buffer of " + std::to_string(b.length) + " bytes, a frame needs " +
                      std::to_string(plan_.needed),
                  why);
    void* p = io_.mmap(b.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, b.m.offset);
    if (p == MAP_FAILED) return fail(now_ns, "mmap", errno, {}, why);
    buffers_[i] = {p, b.length};
    n_buffers_ = static_cast<int>(i) + 1;
  }
  for (int i = 0; i < n_buffers_; ++i) {
    v4l2_buffer b{};
    b.type = kCaptureType;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = static_cast<std::uint32_t>(i);
    if (xioctl(VIDIOC_QBUF, &b) < 0) return fail(now_ns, "VIDIOC_QBUF", errno, {}, why);
  }
  int type = kCaptureType;
  if (xioctl(VIDIOC_STREAMON, &type) < 0) {
    const int e = errno;
    return fail(now_ns, "VIDIOC_STREAMON", e,
                e == ENOSPC ? "the USB bus has no isochronous bandwidth left for this camera "
                              "(each UVC camera reserves it, even for MJPEG; two on one USB 2.0 "
                              "bus often do not fit): use MJPEG, a lower resolution or frame "
                              "rate, cameras on separate root hubs, or one dual-sensor "
                              "side-by-side device"
                            : std::string{},
                why);
  }
  streaming_ = true;
  state_ = CaptureState::streaming;
  retry_ = false;
  arm_ = false;
  backoff_ns_ = cfg_.min_backoff_ns;
  have_sequence_ = false;  // STREAMON restarts the driver's counter
  lost_in_ = "";
  if (stats_.opens++ > 0) ++stats_.reopens;
  return true;
}

void Capture::lose(int err, const char* call) {
  teardown();
  state_ = CaptureState::lost;
  retry_ = true;
  arm_ = true;
  stats_.last_errno = err;
  lost_in_ = call;
  ++stats_.losses;
}

bool Capture::maintain(std::int64_t now_ns) {
  if (state_ == CaptureState::streaming) return true;
  if (!retry_) return false;
  if (arm_) {
    arm_ = false;
    next_try_ns_ = now_ns + backoff_ns_;
    backoff_ns_ = std::min(backoff_ns_ * 2, cfg_.max_backoff_ns);
  }
  if (now_ns < next_try_ns_) return false;
  return open(now_ns);
}

void Capture::copy_out(const std::uint8_t* src, cv::Mat& dst) const {
  const std::size_t row = static_cast<std::size_t>(dst.cols) * dst.elemSize();
  for (int y = 0; y < dst.rows; ++y) {
    const std::uint8_t* s = src + plan_.stride * static_cast<std::size_t>(y);
    std::uint8_t* d = dst.ptr<std::uint8_t>(y);
    if (plan_.direct) {
      std::memcpy(d, s, row);
    } else {
      s += plan_.offset;
      for (int x = 0; x < dst.cols; ++x) d[x] = s[x * plan_.step];
    }
  }
}

FrameStatus Capture::poll_frame(int timeout_ms, Frame& out) {
  if (timeout_ms < 0)
    throw std::invalid_argument(
        "v4l2 poll_frame: timeout_ms must be >= 0 (an endless wait "
        "hangs on an unplugged camera)");
  const int type = cfg_.format == PixelFormat::gray ? CV_8UC1 : CV_8UC3;
  if (out.image.rows != cfg_.height || out.image.cols != cfg_.width || out.image.type() != type)
    throw std::invalid_argument(
        "v4l2 poll_frame: out.image must be the configured size and "
        "type (Capture::prepare makes it)");
  if (state_ != CaptureState::streaming) return FrameStatus::not_streaming;

  const std::int64_t deadline = timeout_ms > 0 ? now_() + timeout_ms * 1'000'000LL : 0;
  int wait_ms = timeout_ms;
  for (;;) {
    const PollEvents ev = io_.poll(fd_, wait_ms);
    if (ev.rc < 0) {
      const int e = errno;
      if (e == EINTR) {
        ++stats_.interrupted;
        wait_ms = timeout_ms > 0 ? ms_until(deadline, now_()) : 0;
        continue;
      }
      lose(e, "poll");
      return FrameStatus::lost;
    }
    if (ev.error) {
      lose(ENODEV, "poll (POLLERR)");
      return FrameStatus::lost;
    }
    if (ev.rc == 0 || !ev.ready) {
      ++stats_.timeouts;
      return FrameStatus::none;
    }
    break;
  }

  v4l2_buffer b{};
  b.type = kCaptureType;
  b.memory = V4L2_MEMORY_MMAP;
  if (xioctl(VIDIOC_DQBUF, &b) < 0) {
    const int e = errno;
    if (e == EAGAIN) {
      ++stats_.would_block;
      return FrameStatus::none;
    }
    lose(e, "VIDIOC_DQBUF");  // ENODEV, EIO: unplugged; anything else: a reset is the cure
    return FrameStatus::lost;
  }
  if (b.index >= static_cast<std::uint32_t>(n_buffers_)) {
    lose(EINVAL, "VIDIOC_DQBUF (buffer index)");
    return FrameStatus::lost;
  }

  const bool good = !(b.flags & V4L2_BUF_FLAG_ERROR) && b.bytesused >= plan_.needed;
  if (good) {
    copy_out(static_cast<const std::uint8_t*>(buffers_[b.index].start), out.image);
    const std::int64_t ts = static_cast<std::int64_t>(b.timestamp.tv_sec) * 1'000'000'000 +
                            static_cast<std::int64_t>(b.timestamp.tv_usec) * 1000;
    const bool mono =
        (b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC && ts > 0;
    out.driver_stamp = mono;
    out.stamp_ns = mono ? ts : now_();
    out.start_of_exposure =
        mono && (b.flags & V4L2_BUF_FLAG_TSTAMP_SRC_MASK) == V4L2_BUF_FLAG_TSTAMP_SRC_SOE;
    if (!mono) ++stats_.timestamp_fallbacks;
  } else {
    ++stats_.bad_frames;
  }
  // A step back (or none) is the driver restarting its counter, not a drop.
  const std::uint32_t d = b.sequence - last_sequence_;
  const std::uint32_t gap = have_sequence_ && d >= 1 && d < 0x8000'0000u ? d - 1 : 0;
  have_sequence_ = true;
  last_sequence_ = b.sequence;
  stats_.drops += gap;

  if (xioctl(VIDIOC_QBUF, &b) < 0) {
    lose(errno, "VIDIOC_QBUF");
    return FrameStatus::lost;
  }
  if (!good) return FrameStatus::none;
  out.sequence = b.sequence;
  out.dropped_before = gap;
  ++stats_.frames;
  return FrameStatus::frame;
}

}  // namespace nearfar::drivers::v4l2
