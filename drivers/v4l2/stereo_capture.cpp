#include "drivers/v4l2/stereo_capture.hpp"

#include <stdexcept>
#include <utility>

namespace nearfar::drivers::v4l2 {
namespace {

Side other(Side s) {
  return s == Side::left ? Side::right : Side::left;
}
int idx(Side s) {
  return s == Side::left ? 0 : 1;
}

const StereoConfig& validated(const StereoConfig& c) {
  if (c.left_path.empty()) throw std::invalid_argument("stereo capture: left_path is empty");
  if (c.layout == StereoLayout::two_devices) {
    if (c.right_path.empty())
      throw std::invalid_argument("stereo capture: right_path is empty (two_devices layout)");
    if (c.right_path == c.left_path)
      throw std::invalid_argument("stereo capture: left_path and right_path must differ (" +
                                  c.left_path + "); one device is the side_by_side layout");
  }
  if (c.max_skew_ns < 0)
    throw std::invalid_argument("stereo capture: max_skew_ns must be >= 0 (0: half a frame)");
  if (c.fps <= 0) throw std::invalid_argument("stereo capture: fps must be > 0");
  return c;
}

CaptureConfig eye_config(const StereoConfig& c, const std::string& path) {
  CaptureConfig e;
  e.path = path;
  e.width = c.layout == StereoLayout::side_by_side ? 2 * c.width : c.width;
  e.height = c.height;
  e.fps = c.fps;
  e.format = PixelFormat::bgr24;
  e.buffers = c.buffers;
  e.min_backoff_ns = c.min_backoff_ns;
  e.max_backoff_ns = c.max_backoff_ns;
  return e;
}

}  // namespace

StereoPairer::StereoPairer(std::int64_t max_skew_ns) : max_skew_ns_(max_skew_ns) {
  if (max_skew_ns < 0) throw std::invalid_argument("stereo pairer: max_skew_ns must be >= 0");
}

void StereoPairer::reset() {
  waiting_[0] = waiting_[1] = false;
}

void StereoPairer::drop(int side) {
  waiting_[side] = false;
  ++(side == 0 ? stats_.dropped_left : stats_.dropped_right);
}

Offer StereoPairer::offer(Side side, std::int64_t stamp_ns) {
  const int s = index(side), o = 1 - s;
  if ((paired_once_[s] && stamp_ns <= last_paired_[s]) || (waiting_[s] && stamp_ns <= stamp_[s])) {
    ++stats_.out_of_order;
    ++(s == 0 ? stats_.dropped_left : stats_.dropped_right);
    return Offer::dropped;
  }
  if (waiting_[s]) drop(s);  // superseded: the newest frame of a side is the one to pair
  if (waiting_[o]) {
    const std::int64_t skew = stamp_ns - stamp_[o];
    if ((skew < 0 ? -skew : skew) <= max_skew_ns_) {
      waiting_[o] = false;
      stamp_[s] = stamp_ns;
      last_paired_[s] = stamp_ns;
      last_paired_[o] = stamp_[o];
      paired_once_[0] = paired_once_[1] = true;
      ++stats_.pairs;
      return Offer::paired;
    }
    if (stamp_ns < stamp_[o]) {
      ++(s == 0 ? stats_.dropped_left : stats_.dropped_right);
      return Offer::dropped;
    }
    drop(o);
  }
  waiting_[s] = true;
  stamp_[s] = stamp_ns;
  return Offer::waiting;
}

void split_side_by_side(const cv::Mat& frame, cv::Mat& left, cv::Mat& right, bool swap) {
  if (frame.empty() || frame.cols % 2 != 0)
    throw std::invalid_argument("split_side_by_side: the frame's width must be even and > 0");
  const int w = frame.cols / 2;
  for (const cv::Mat* m : {&left, &right}) {
    if (m->rows != frame.rows || m->cols != w || m->type() != frame.type())
      throw std::invalid_argument(
          "split_side_by_side: left and right must be preallocated with half the frame's "
          "width, its height and its type");
  }
  const cv::Mat first = frame.colRange(0, w), second = frame.colRange(w, 2 * w);
  (swap ? second : first).copyTo(left);
  (swap ? first : second).copyTo(right);
}

StereoCapture::StereoCapture(const StereoConfig& config, Io& io, NowFn now)
    : cfg_(validated(config)),
      left_(eye_config(cfg_, cfg_.left_path), io, now),
      pairer_(cfg_.max_skew_ns > 0 ? cfg_.max_skew_ns : 500'000'000 / cfg_.fps) {
  if (cfg_.layout == StereoLayout::two_devices)
    right_.emplace(eye_config(cfg_, cfg_.right_path), io, std::move(now));
  for (int i = 0; i < device_count(); ++i) {
    device(i).prepare(incoming_[i]);
    device(i).prepare(waiting_[i]);
  }
  max_steps_ = 4 * (cfg_.buffers + 2);
}

void StereoCapture::prepare(StereoPair& p) const {
  p.left.create(cfg_.height, cfg_.width, CV_8UC3);
  p.right.create(cfg_.height, cfg_.width, CV_8UC3);
}

bool StereoCapture::open(std::int64_t now_ns, std::string* why) {
  std::string msg, one;
  bool ok = left_.open(now_ns, &one);
  if (!ok) msg = one;
  if (right_ && !right_->open(now_ns, &one)) {
    msg += (msg.empty() ? "" : "; ") + one;
    ok = false;
  }
  if (!ok && why) *why = msg;
  return ok;
}

void StereoCapture::close() {
  left_.close();
  if (right_) right_->close();
  pairer_.reset();
}

bool StereoCapture::maintain(std::int64_t now_ns) {
  const bool l = left_.maintain(now_ns);
  const bool r = !right_ || right_->maintain(now_ns);
  return l && r;
}

bool StereoCapture::streaming() const {
  return left_.state() == CaptureState::streaming &&
         (!right_ || right_->state() == CaptureState::streaming);
}

bool StereoCapture::emit(Side arrived, StereoPair& out) {
  const Frame& l = arrived == Side::left ? incoming_[0] : waiting_[0];
  const Frame& r = arrived == Side::right ? incoming_[1] : waiting_[1];
  l.image.copyTo(out.left);
  r.image.copyTo(out.right);
  out.left_stamp_ns = l.stamp_ns;
  out.right_stamp_ns = r.stamp_ns;
  out.seq = ++seq_;
  return true;
}

bool StereoCapture::poll_pair(int timeout_ms, StereoPair& out) {
  for (const cv::Mat* m : {&out.left, &out.right}) {
    if (m->rows != cfg_.height || m->cols != cfg_.width || m->type() != CV_8UC3)
      throw std::invalid_argument("stereo poll_pair: out must be made by StereoCapture::prepare");
  }
  if (!right_) {
    Frame& f = incoming_[0];
    if (left_.poll_frame(timeout_ms, f) != FrameStatus::frame) return false;
    split_side_by_side(f.image, out.left, out.right, cfg_.swap_halves);
    out.left_stamp_ns = out.right_stamp_ns = f.stamp_ns;
    out.seq = ++seq_;
    return true;
  }
  // Wait on the side the waiting frame lacks: its partner is what the pair needs.
  Side s = pairer_.waiting(Side::left) ? Side::right : Side::left;
  if (cap(s).state() != CaptureState::streaming) s = other(s);
  int wait_ms = timeout_ms;
  int idle = 0;  // consecutive polls that brought nothing
  for (int step = 0; step < max_steps_ && idle < 2; ++step) {
    Frame& in = incoming_[idx(s)];
    const FrameStatus st = cap(s).poll_frame(wait_ms, in);
    wait_ms = 0;
    if (st != FrameStatus::frame) {
      ++idle;
      s = other(s);
      continue;
    }
    idle = 0;
    switch (pairer_.offer(s, in.stamp_ns)) {
      case Offer::waiting:
        std::swap(in, waiting_[idx(s)]);
        s = other(s);
        break;
      case Offer::paired:
        return emit(s, out);
      case Offer::dropped:
        break;  // a newer one of the same side may be queued
    }
  }
  return false;
}

}  // namespace nearfar::drivers::v4l2
