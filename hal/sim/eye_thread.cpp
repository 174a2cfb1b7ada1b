#include "hal/sim/eye_thread.hpp"

namespace nearfar::sim {

EyeThread::EyeThread(const World& world, const CameraParams& params)
    : renderer_(world, params), thread_([this] { run(); }) {}

EyeThread::~EyeThread() {
  {
    std::lock_guard<std::mutex> lock(m_);
    quit_ = true;
  }
  cv_.notify_all();
  thread_.join();
}

void EyeThread::start(const CameraPose& cam, cv::Mat& out, float gain, float noise_sigma,
                      std::uint64_t noise_seed) {
  {
    std::lock_guard<std::mutex> lock(m_);
    cam_ = cam;
    out_ = &out;
    gain_ = gain;
    noise_ = noise_sigma;
    seed_ = noise_seed;
    job_ = true;
  }
  cv_.notify_all();
}

void EyeThread::wait() {
  std::unique_lock<std::mutex> lock(m_);
  cv_.wait(lock, [&] { return !job_; });
}

void EyeThread::run() {
  std::unique_lock<std::mutex> lock(m_);
  for (;;) {
    cv_.wait(lock, [&] { return job_ || quit_; });
    if (quit_) return;
    lock.unlock();
    renderer_.render_view(cam_, *out_, nullptr, gain_, noise_, seed_);
    lock.lock();
    job_ = false;
    cv_.notify_all();
  }
}

}  // namespace nearfar::sim
