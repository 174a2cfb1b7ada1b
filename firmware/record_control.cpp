#include "firmware/record_control.hpp"

#include <ctime>
#include <filesystem>

namespace nearfar::firmware {

RecordControl::RecordControl(RecorderConfig base, std::string root, const hal::Clock& clock,
                             RecorderSlot& slot)
    : base_(std::move(base)), root_(std::move(root)), clock_(clock), slot_(slot) {}

RecordControl::~RecordControl() {
  std::string ignored;
  stop(ignored);
}

bool RecordControl::start(std::string& message) {
  if (root_.empty()) {
    message = "recording is not configured (start nearfard with --record-root DIR)";
    return false;
  }
  if (recorder_) {
    message = "already recording to " + recorder_->dir();
    return false;
  }
  if (slot_.current()) {
    message = "the loop is already recording (--record)";
    return false;
  }
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "%Y%m%d-%H%M%S", &tm);
  RecorderConfig rc = base_;
  rc.dir = root_ + "/" + stamp;
  for (int i = 1; std::filesystem::exists(rc.dir); ++i)
    rc.dir = root_ + "/" + stamp + "-" + std::to_string(i);
  try {
    std::filesystem::create_directories(root_);
    recorder_ = std::make_unique<Recorder>(rc, clock_);
    recorder_->start();
  } catch (const std::exception& e) {
    recorder_.reset();
    message = e.what();
    return false;
  }
  slot_.install(recorder_.get());
  message = "recording to " + rc.dir;
  return true;
}

bool RecordControl::stop(std::string& message) {
  if (!recorder_) {
    message = "not recording";
    return false;
  }
  slot_.remove();
  recorder_->stop();
  const RecorderStats s = recorder_->stats();
  message = "stopped; " + std::to_string(s.frames_written) + " frames, " +
            std::to_string(s.records_written) + " records, " + std::to_string(s.dropped_total) +
            " dropped, in " + recorder_->dir() +
            (s.failed ? " (FAILED: " + recorder_->error() + ")" : "");
  recorder_.reset();
  return true;
}

std::string RecordControl::status() const {
  if (!recorder_) return root_.empty() ? "not available (no --record-root)" : "off";
  const RecorderStats s = recorder_->stats();
  return "recording to " + recorder_->dir() + ": " + std::to_string(s.frames_written) +
         " frames, " + std::to_string(s.dropped_total) + " dropped" +
         (s.failed ? ", FAILED: " + recorder_->error() : "");
}

}  // namespace nearfar::firmware
