#pragma once
// One V4L2 capture device (a UVC camera, vivid in the QEMU guest) streaming through mmap
// buffers: the device fills them, poll_frame() copies the oldest filled one into the caller's
// image and hands the buffer straight back, so the driver never runs out of buffers.
//
// open(): O_RDWR | O_NONBLOCK (a blocking VIDIOC_DQBUF can hang forever on an unplugged
// camera), QUERYCAP (capture + streaming), S_FMT (the size must come back as asked), S_PARM
// (best effort), REQBUFS, QUERYBUF + mmap per buffer, QBUF all, STREAMON.
// Formats: BGR24 for PixelFormat::bgr24 (libv4lconvert makes it from YUYV or MJPEG); for
// PixelFormat::gray the luma of GREY, a packed YUV 4:2:2 or a planar YUV format, since
// libv4lconvert cannot make GREY but can make YUV420 from whatever it decodes.
//
// Unplug: DQBUF fails with ENODEV (or EIO), or poll reports POLLERR. The capture is then lost:
// STREAMOFF, munmap every buffer, close; maintain() reopens the path after a backoff and redoes
// every step (a driver that skips one, e.g. REQBUFS, is left with a failing QBUF). The backoff
// runs from the first maintain() after the loss, starts at min_backoff_ns, doubles per failed
// reopen up to max_backoff_ns and resets on success. Nothing gives up for good.
//
// Time: driver stamps are trusted as CLOCK_MONOTONIC only when the buffer says so
// (V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC); otherwise the frame is stamped with the injected now()
// at dequeue, which must therefore run on CLOCK_MONOTONIC too on a real camera.
#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>

#include <opencv2/core.hpp>

#include "drivers/v4l2/v4l2_io.hpp"

namespace nearfar::drivers::v4l2 {

enum class PixelFormat : std::uint8_t { gray, bgr24 };  // CV_8UC1, CV_8UC3

struct CaptureConfig {
  std::string path;  // /dev/video0, /dev/v4l/by-id/...-video-index0
  int width = 640;
  int height = 360;
  int fps = 30;
  PixelFormat format = PixelFormat::bgr24;
  int buffers = 4;  // asked of REQBUFS; the driver may grant more (at most kMaxBuffers)
  std::int64_t min_backoff_ns = 100'000'000;
  std::int64_t max_backoff_ns = 2'000'000'000;
};

enum class CaptureState : std::uint8_t { closed, streaming, lost };

struct Frame {
  cv::Mat image;                     // created by Capture::prepare() (config size and type)
  std::int64_t stamp_ns = 0;         // CLOCK_MONOTONIC
  std::uint32_t sequence = 0;        // the driver's frame counter
  std::uint32_t dropped_before = 0;  // frames the driver skipped just before this one
  bool driver_stamp = false;         // false: stamped with now() at dequeue (no monotonic flag)
  bool start_of_exposure = false;    // the driver stamp is the start of exposure, not the end
};

struct CaptureStats {
  std::uint64_t frames = 0;              // delivered
  std::uint64_t drops = 0;               // sequence gaps: frames the driver had no buffer for
  std::uint64_t opens = 0, reopens = 0;  // successful opens; those after the first
  std::uint64_t open_failures = 0, losses = 0;
  std::uint64_t timestamp_fallbacks = 0;  // frames stamped with now()
  std::uint64_t timeouts = 0, would_block = 0, interrupted = 0;
  std::uint64_t bad_frames = 0;  // V4L2_BUF_FLAG_ERROR or short; re-queued, not given
  int last_errno = 0;            // of the last failure (open step, loss)
};

enum class FrameStatus : std::uint8_t {
  frame,          // `out` holds a new frame
  none,           // nothing within the timeout (or EAGAIN, or a bad frame)
  lost,           // the device went away in this call; state() is lost, maintain() reopens
  not_streaming,  // closed or lost before the call
};

using NowFn = std::function<std::int64_t()>;
std::int64_t monotonic_now_ns();  // CLOCK_MONOTONIC, the clock of V4L2's monotonic stamps

class Capture {
 public:
  static constexpr int kMaxBuffers = 32;

  // Throws std::invalid_argument naming the parameter: an empty path, a size or fps <= 0, a
  // buffer count outside [2, kMaxBuffers], a backoff that is not 0 < min <= max.
  Capture(CaptureConfig config, Io& io, NowFn now = monotonic_now_ns);
  ~Capture();
  Capture(const Capture&) = delete;
  Capture& operator=(const Capture&) = delete;

  // Every step above; false with `why` (and last_error()) naming the device, the step and the
  // cause when one fails. The capture is then closed, and maintain() retries after the backoff.
  bool open(std::int64_t now_ns, std::string* why = nullptr);
  void close();  // STREAMOFF, munmap, close; no retry until open()

  // Waits up to timeout_ms (>= 0; a wait without end hangs on an unplugged camera) for a frame,
  // copies it into out.image, re-queues the buffer. EINTR restarts the wait with the time left.
  // No heap allocation (also not when the device is lost). Throws std::invalid_argument when
  // out.image is not what prepare() makes, or timeout_ms < 0.
  FrameStatus poll_frame(int timeout_ms, Frame& out);

  // Call regularly: reopens a lost (or failed) device once its backoff has passed. True when
  // streaming afterwards. Allocates only while reopening.
  bool maintain(std::int64_t now_ns);

  void prepare(Frame& f) const;  // allocates f.image

  CaptureState state() const { return state_; }
  const CaptureStats& stats() const { return stats_; }
  const CaptureConfig& config() const { return cfg_; }
  std::int64_t backoff_ns() const { return backoff_ns_; }
  const std::string& last_error() const { return last_error_; }  // of the last failed open
  const char* lost_in() const { return lost_in_; }  // the call that lost the device, or ""
  std::uint32_t device_fourcc() const { return plan_.fourcc; }  // as delivered (after libv4l2)
  std::int64_t frame_interval_ns() const { return frame_interval_ns_; }  // S_PARM's, or 1/fps

 private:
  struct Buffer {
    void* start = nullptr;
    std::size_t length = 0;
  };
  // How a delivered buffer maps onto the output image.
  struct CopyPlan {
    std::uint32_t fourcc = 0;
    std::size_t stride = 0;  // bytes per line of the first (or only) plane
    std::size_t needed = 0;  // bytes a complete frame occupies up to its last pixel
    int step = 1;            // bytes between the output's samples within a line
    int offset = 0;          // of the first sample (the Y of UYVY is the second byte)
    bool direct = true;      // lines copy as they are (GREY, BGR24, a planar luma plane)
  };

  bool fail(std::int64_t now_ns, const char* step, int err, const std::string& detail,
            std::string* why);
  bool negotiate_format(std::string& detail, int& err);
  void teardown();
  void lose(int err, const char* call);
  int xioctl(unsigned long request, void* arg);
  void copy_out(const std::uint8_t* src, cv::Mat& dst) const;

  CaptureConfig cfg_;
  Io& io_;
  NowFn now_;
  int fd_ = -1;
  bool streaming_ = false;
  CaptureState state_ = CaptureState::closed;
  bool retry_ = false;  // maintain() should reopen
  bool arm_ = false;    // the backoff starts at the next maintain() (set by a loss)
  std::int64_t next_try_ns_ = 0, backoff_ns_ = 0;
  std::array<Buffer, kMaxBuffers> buffers_{};
  int n_buffers_ = 0;
  CopyPlan plan_;
  std::int64_t frame_interval_ns_ = 0;
  bool have_sequence_ = false;
  std::uint32_t last_sequence_ = 0;
  CaptureStats stats_;
  std::string last_error_;
  const char* lost_in_ = "";
};

// "YUYV" for V4L2_PIX_FMT_YUYV: for messages.
std::string fourcc_name(std::uint32_t fourcc);

}  // namespace nearfar::drivers::v4l2
