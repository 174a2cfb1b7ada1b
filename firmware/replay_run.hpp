#pragma once
// --hal replay --log DIR: feeds a recording through the same navigator and control loop, in
// lockstep on the recording's timeline, and compares the wheel commands with the recorded ones.
// The mission (goal, map extent) comes from --world, as it does for a simulated run. With
// --mode far the replay prints FAR-OD's held-out error and confusion: a recorded drive is a
// fixed test set for the online classifier.
#include "firmware/farod_worker.hpp"
#include "firmware/options.hpp"
#include "firmware/robot_config.hpp"

namespace nearfar::firmware {

struct ReplayOutcome {
  std::size_t commands = 0, recorded = 0, identical = 0;  // compared in order
  bool truncated = false;
  std::string detail;
  std::string first_difference;  // "" when every compared command matched
  // --mode far / far-trained: the worker's summary. The recording fixes the classifier's input
  // (images, clouds, poses) whatever it decides, so two models or label rules replayed on one
  // log are measured on the same frames; a live run's drive, and so its frames, follows its
  // own far map.
  bool has_farod = false;
  FarodSummary farod;
};

ReplayOutcome replay_log(const Options& options, const RobotConfig& config);
// Prints the outcome; exit code 0 when every command matched, 1 otherwise.
int replay_main(const Options& options, const RobotConfig& config);

}  // namespace nearfar::firmware
