#include "hal/linux/v4l2_camera.hpp"

#include <stdexcept>
#include <string>

namespace nearfar::linux_hal {
namespace {

StereoCalibration with_mount(StereoCalibration c, const StereoCalibration& m) {
  c.mount_x_m = m.mount_x_m;
  c.mount_y_m = m.mount_y_m;
  c.camera_height_m = m.camera_height_m;
  c.camera_pitch_deg = m.camera_pitch_deg;
  return c;
}

}  // namespace

V4l2Camera::V4l2Camera(const V4l2CameraParams& params, drivers::v4l2::Io& io,
                       std::function<std::int64_t()> clock_now)
    : params_(params),
      now_(std::move(clock_now)),
      capture_(params.capture, io, drivers::v4l2::monotonic_now_ns),
      rectifier_(params.rig, params.output_width),
      calib_(with_mount(rectifier_.calibration(), params.mount)) {
  if (params.rig.size != cv::Size(params.capture.width, params.capture.height))
    throw std::invalid_argument(
        "camera: the calibration " + params.rig.source + " is for " +
        std::to_string(params.rig.size.width) + "x" + std::to_string(params.rig.size.height) +
        " images, the capture is configured for " + std::to_string(params.capture.width) + "x" +
        std::to_string(params.capture.height));
  offset_ns_ = now_() - drivers::v4l2::monotonic_now_ns();
  capture_.prepare(raw_);
  frames_.prepare([&](hal::StereoFrame& f) { prepare(f); });
  publish_status();
}

void V4l2Camera::pump(int wait_ms) {
  const std::int64_t raw_now = drivers::v4l2::monotonic_now_ns();
  if (!opened_once_) {
    opened_once_ = true;
    capture_.open(raw_now);
  } else {
    capture_.maintain(raw_now);
  }
  if (capture_.streaming()) {
    ever_streamed_ = true;
    if (capture_.poll_pair(wait_ms, raw_)) {
      hal::StereoFrame& f = frames_.write_buffer();
      rectifier_.rectify(raw_.left, raw_.right, f.left, f.right);
      // uvcvideo stamps the start of exposure (TSTAMP_SRC_SOE); see the header.
      const std::int64_t shift = capture_.device(0).frame_interval_ns() / 2;
      f.left_stamp_ns = raw_.left_stamp_ns + offset_ns_ + shift;
      f.right_stamp_ns = raw_.right_stamp_ns + offset_ns_ + shift;
      f.seq = ++seq_;
      frames_.publish();
    }
  }
  publish_status();
}

void V4l2Camera::publish_status() {
  hal::DeviceStatus s;
  for (int i = 0; i < capture_.device_count(); ++i) {
    const auto& st = capture_.device(i).stats();
    s.errors += st.drops + st.losses + st.bad_frames + st.open_failures;
  }
  if (!configured_.load(std::memory_order_relaxed)) {
    s.health = hal::Health::unconfigured;
  } else if (capture_.streaming()) {
    s.health =
        active_.load(std::memory_order_relaxed) ? hal::Health::active : hal::Health::inactive;
  } else {
    s.health = ever_streamed_ ? hal::Health::fault : hal::Health::inactive;
    for (int i = 0; i < capture_.device_count(); ++i) {
      const auto& d = capture_.device(i);
      if (d.state() != drivers::v4l2::CaptureState::streaming) {
        s.set_detail(d.last_error().empty() ? std::string_view(d.config().path)
                                            : std::string_view(d.last_error()));
        break;
      }
    }
  }
  status_.store(s);
}

bool V4l2Camera::configure() {
  configured_ = true;
  return true;
}

bool V4l2Camera::activate() {
  configured_ = true;
  active_ = true;
  return true;
}

bool V4l2Camera::recover() {
  const hal::DeviceStatus s = status();
  return s.health != hal::Health::fault;
}

hal::DeviceStatus V4l2Camera::status() const {
  hal::DeviceStatus s;
  if (!status_.try_load(s)) {
    s.health = hal::Health::fault;
    s.set_detail("status unreadable (writer busy)");
  }
  return s;
}

bool V4l2Camera::read_latest(hal::StereoFrame& out) {
  if (!active_.load(std::memory_order_relaxed) || !frames_.fetch()) return false;
  const hal::StereoFrame& f = frames_.read_buffer();
  f.left.copyTo(out.left);
  f.right.copyTo(out.right);
  out.left_stamp_ns = f.left_stamp_ns;
  out.right_stamp_ns = f.right_stamp_ns;
  out.seq = f.seq;
  return true;
}

}  // namespace nearfar::linux_hal
