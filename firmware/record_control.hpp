#pragma once
// Recording started and stopped by the operator (`record start|stop` in the shell): each start
// makes a new log directory ROOT/YYYYmmdd-HHMMSS (the same format as --record, replayable with
// --hal replay) and hands the recorder to the loop through its RecorderSlot; stop takes it back
// and makes everything durable. Runs on the shell's thread (it creates files and joins the
// writer), never on the loop's.
#include <cstdint>
#include <memory>
#include <string>

#include "firmware/recorder.hpp"
#include "firmware/recorder_slot.hpp"
#include "hal/clock.hpp"

namespace nearfar::firmware {

class RecordControl {
 public:
  // `root` "" = recording is not available (start says so). `base.dir` is ignored.
  RecordControl(RecorderConfig base, std::string root, const hal::Clock& clock, RecorderSlot& slot);
  ~RecordControl();  // stops a recording in progress
  RecordControl(const RecordControl&) = delete;
  RecordControl& operator=(const RecordControl&) = delete;

  // True and the directory in `message`, or false and why.
  bool start(std::string& message);
  bool stop(std::string& message);
  bool active() const { return recorder_ != nullptr; }
  std::string status() const;

 private:
  RecorderConfig base_;
  std::string root_;
  const hal::Clock& clock_;
  RecorderSlot& slot_;
  std::unique_ptr<Recorder> recorder_;
};

}  // namespace nearfar::firmware
