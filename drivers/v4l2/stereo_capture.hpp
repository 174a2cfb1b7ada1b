#pragma once
// A stereo pair from V4L2: either two free-running cameras whose frames are paired by
// timestamp, or one dual-sensor device delivering both views side by side in one frame (the
// way out when two UVC cameras do not fit on one USB 2.0 bus). Output: BGR images of one eye's
// size and both stamps, into buffers the caller allocated once.
//
// Pairing (StereoPairer, pure): two free-running cameras can be up to half a frame apart, so
// each side keeps its newest frame; a pair is emitted when |t_left - t_right| <= max_skew_ns,
// and otherwise the older frame is dropped and counted. A frame not newer than its side's last
// paired (or waiting) frame is dropped as out of order, so pairs come out in time order.
#include <cstdint>
#include <optional>
#include <string>

#include <opencv2/core.hpp>

#include "drivers/v4l2/v4l2_capture.hpp"

namespace nearfar::drivers::v4l2 {

enum class Side : std::uint8_t { left = 0, right = 1 };

struct PairerStats {
  std::uint64_t pairs = 0;
  std::uint64_t dropped_left = 0, dropped_right = 0;  // all discarded frames, per side
  std::uint64_t out_of_order = 0;                     // of those, the ones not newer
};

// What happened to an offered frame.
enum class Offer : std::uint8_t {
  waiting,  // kept as its side's newest; it waits for the other side
  paired,   // it completes a pair with the other side's waiting frame
  dropped,  // discarded: older than the other side's waiting frame and too far apart from it,
            // or out of order
};

class StereoPairer {
 public:
  // Throws std::invalid_argument if max_skew_ns < 0.
  explicit StereoPairer(std::int64_t max_skew_ns);

  // No heap allocation. After `paired`, left_stamp_ns() / right_stamp_ns() are the pair's.
  Offer offer(Side side, std::int64_t stamp_ns);
  void reset();  // forgets the waiting frame (not the stats, nor the order)

  // At most one side waits at a time: two waiting frames are resolved when the second arrives.
  bool waiting(Side side) const { return waiting_[index(side)]; }
  std::int64_t left_stamp_ns() const { return stamp_[0]; }
  std::int64_t right_stamp_ns() const { return stamp_[1]; }
  std::int64_t max_skew_ns() const { return max_skew_ns_; }
  const PairerStats& stats() const { return stats_; }

 private:
  static int index(Side s) { return s == Side::left ? 0 : 1; }
  void drop(int side);

  std::int64_t max_skew_ns_;
  bool waiting_[2] = {false, false};
  std::int64_t stamp_[2] = {0, 0};  // waiting or last paired, per side
  bool paired_once_[2] = {false, false};
  std::int64_t last_paired_[2] = {0, 0};
  PairerStats stats_;
};

// Copies the halves of a side-by-side frame (left view in the left half unless swap) into
// left/right, which must be preallocated: half the width, the same height and type. No heap
// allocation. Throws std::invalid_argument otherwise, or if the frame's width is odd.
void split_side_by_side(const cv::Mat& frame, cv::Mat& left, cv::Mat& right, bool swap = false);

enum class StereoLayout : std::uint8_t { two_devices, side_by_side };

struct StereoConfig {
  StereoLayout layout = StereoLayout::two_devices;
  std::string left_path;   // the one device for side_by_side
  std::string right_path;  // unused for side_by_side
  int width = 640;         // of one eye: a side-by-side device delivers 2 * width x height
  int height = 360;
  int fps = 30;
  int buffers = 4;
  std::int64_t max_skew_ns = 0;  // 0: half a frame period at fps
  bool swap_halves = false;      // side_by_side: the left view is the right half
  std::int64_t min_backoff_ns = 100'000'000;
  std::int64_t max_backoff_ns = 2'000'000'000;
};

struct StereoPair {
  cv::Mat left, right;  // CV_8UC3 BGR, width x height; made by StereoCapture::prepare()
  std::int64_t left_stamp_ns = 0, right_stamp_ns = 0;  // CLOCK_MONOTONIC (see Capture)
  std::uint64_t seq = 0;                               // 1 for the first pair, +1 per pair
};

class StereoCapture {
 public:
  // Throws std::invalid_argument for a bad configuration (as Capture does, and a missing path,
  // the same path twice, a negative max_skew_ns).
  StereoCapture(const StereoConfig& config, Io& io, NowFn now = monotonic_now_ns);

  // Opens every device (each is tried even if another fails); false with `why` naming the
  // ones that failed. Those retry in maintain().
  bool open(std::int64_t now_ns, std::string* why = nullptr);
  void close();
  bool maintain(std::int64_t now_ns);  // true when every device streams

  // Waits at most timeout_ms for the frame the next pair lacks, then takes what else is
  // queued without waiting, until a pair forms or no device has anything. True with `out`
  // filled when a pair formed; false at once when no device streams. No heap allocation.
  // Throws std::invalid_argument if `out` was not made by prepare().
  bool poll_pair(int timeout_ms, StereoPair& out);

  void prepare(StereoPair& p) const;  // allocates

  bool streaming() const;
  int device_count() const { return right_ ? 2 : 1; }
  // i < device_count(); 0 is the left (or only) device.
  const Capture& device(int i) const { return i == 0 ? left_ : *right_; }
  const StereoPairer& pairer() const { return pairer_; }
  std::uint64_t pairs() const { return seq_; }
  const StereoConfig& config() const { return cfg_; }

 private:
  Capture& cap(Side s) { return s == Side::left ? left_ : *right_; }
  bool emit(Side arrived, StereoPair& out);

  StereoConfig cfg_;
  Capture left_;
  std::optional<Capture> right_;
  StereoPairer pairer_;
  Frame incoming_[2];  // what poll_frame writes into, per side
  Frame waiting_[2];   // the side's frame the pairer keeps waiting (swapped in, not copied)
  std::uint64_t seq_ = 0;
  int max_steps_ = 0;
};

}  // namespace nearfar::drivers::v4l2
