#pragma once
// The stereo camera as the HAL's StereoCamera: drivers/v4l2's StereoCapture (two V4L2 devices
// paired by timestamp, or one side-by-side device), rectified with the rig's calibration
// (nav/stereo/rectifier), handed to the loop through a latest-value slot. pump() belongs to the
// camera's device I/O thread.
//
// Time: V4L2 stamps are raw CLOCK_MONOTONIC; the HAL's timeline is the firmware's Clock, which
// may be shifted (MonotonicClock(start_at_zero)): the offset is measured once at construction.
// StereoFrame promises mid-exposure stamps; uvcvideo stamps the start of exposure and the
// exposure time is the camera's business, so mid-exposure is taken as start + half a frame
// interval: off by at most half a frame period (less the exposure), which the pose history
// interpolates over. A driver that stamps the end of the frame is a frame interval late.
//
// Unplugged camera: the capture reports the loss, the slot stops being refreshed (the loop sees
// a stale camera and stops the robot), status() says fault, and pump() keeps reopening with
// the driver's backoff; frames flow again by themselves when the device is back.
// cv::remap allocates a little per frame (nav/stereo/rectifier.hpp): on this I/O thread, never
// on the loop.
#include <atomic>
#include <cstdint>
#include <functional>

#include "drivers/v4l2/stereo_capture.hpp"
#include "hal/latest_slot.hpp"
#include "hal/stereo_camera.hpp"
#include "nav/stereo/rectifier.hpp"

namespace nearfar::linux_hal {

struct V4l2CameraParams {
  drivers::v4l2::StereoConfig capture;
  StereoRig rig;            // raw calibration of the pair (size must match the capture's)
  StereoCalibration mount;  // mount fields for the rectified calibration (robot config)
  int output_width = 0;     // 0: the rectified size; else downscaled to this width
};

class V4l2Camera final : public hal::StereoCamera {
 public:
  // `clock_now`: the HAL timeline. Throws std::invalid_argument / std::runtime_error for a
  // capture config or a calibration that does not fit (naming what).
  V4l2Camera(const V4l2CameraParams& params, drivers::v4l2::Io& io,
             std::function<std::int64_t()> clock_now);

  // The camera thread's iteration: reopen when due, wait at most wait_ms for a pair, rectify
  // and publish it.
  void pump(int wait_ms);

  std::string_view name() const override { return "camera"; }
  bool configure() override;
  bool activate() override;
  void deactivate() override { active_ = false; }
  bool recover() override;
  hal::DeviceStatus status() const override;
  const StereoCalibration& calibration() const override { return calib_; }
  bool read_latest(hal::StereoFrame& out) override;

 private:
  void publish_status();

  V4l2CameraParams params_;
  std::function<std::int64_t()> now_;
  std::int64_t offset_ns_ = 0;  // HAL timeline - raw monotonic
  drivers::v4l2::StereoCapture capture_;
  Rectifier rectifier_;
  StereoCalibration calib_;
  drivers::v4l2::StereoPair raw_;
  hal::LatestSlot<hal::StereoFrame> frames_;
  hal::Seqlock<hal::DeviceStatus> status_;
  std::atomic<bool> configured_{false}, active_{false};
  bool ever_streamed_ = false, opened_once_ = false;
  std::uint64_t seq_ = 0;
};

}  // namespace nearfar::linux_hal
