#pragma once
// The right view of the simulated stereo camera, rendered on a thread of its own while the
// stepping thread renders the left (real-time runs only: in lockstep the render costs no
// simulated time, and one thread keeps the worker threads' CPU measurements undisturbed).
//
// Why: in --realtime a frame is published when its render is done, so the renderer's cost
// (~33 ms of CPU for a 320x240 pair) lands in the loop's capture-to-command latency as if it
// were the camera's readout. It is the emulator's cost, not the device's timing; on two
// threads it is about halved, nearer a USB camera's transfer of a frame that size. The images
// are the same either way: each view has its own renderer and noise seed.
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <thread>

#include <opencv2/core.hpp>

#include "hal/sim/renderer.hpp"

namespace nearfar::sim {

class EyeThread {
 public:
  EyeThread(const World& world, const CameraParams& params);
  ~EyeThread();
  EyeThread(const EyeThread&) = delete;
  EyeThread& operator=(const EyeThread&) = delete;

  // Starts rendering one view into `out` (left untouched by the caller until wait()).
  void start(const CameraPose& cam, cv::Mat& out, float gain, float noise_sigma,
             std::uint64_t noise_seed);
  void wait();  // until the view started last is done

 private:
  void run();

  StereoRenderer renderer_;
  std::mutex m_;
  std::condition_variable cv_;
  bool job_ = false, quit_ = false;
  CameraPose cam_{};
  cv::Mat* out_ = nullptr;
  float gain_ = 1.f, noise_ = 0.f;
  std::uint64_t seed_ = 0;
  std::thread thread_;  // last: starts once the members it uses exist
};

}  // namespace nearfar::sim
