#pragma once
// nearfard's command line. Errors throw std::invalid_argument with a message naming the option.
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "hal/sim/world.hpp"

namespace nearfar::firmware {

struct Options {
  std::string hal = "sim";  // sim; mixed (real drivers, emulated devices); replay (a recording)
  // fast: FAST-OD + planners (the paper's mode 1); far: + FAR-OD from the default parameters
  // (2); far-trained: + FAR-OD from a warm-up drive's parameters (3); fused, laser: Kumar et
  // al.'s near range; route: the scripted drive
  std::string mode = "fast";
  std::string save_params;   // far / far-trained: the classifier's parameters at the end
  std::string farod_params;  // far-trained: instead of nav.farod.trained_params
  std::string log;           // --hal replay: the log directory
  std::string record;        // record every run's sensor inputs under this directory
  double stall_at_s = -1.0, stall_s = 0.0;  // --stall AT+DURATION: freeze the loop (tests)
  std::string world = "course1";
  std::string config;  // robot config YAML ("" = built-in defaults)
  std::string script;  // a file of "left_mps right_mps seconds" lines instead of the route
  std::string out;     // output directory ("" = no files)
  std::uint64_t seed = 1;
  int runs = 1;
  bool realtime = false;
  double max_time_s = 300.0;
  int dump = 0;  // write the first N frames (and stop)
  std::vector<sim::FaultSpec> faults;
  // --hal linux: the goal in the odometry frame the robot starts in (x ahead, y left), and how
  // close counts as there.
  bool has_goal = false;
  double goal_x = 0.0, goal_y = 0.0, goal_radius_m = 1.0;
  // Serving (the systemd service): run until SIGTERM, holding when the goal is reached, with
  // READY/WATCHDOG to systemd; the shell's endpoints; the parameter overlay; where `record
  // start` writes.
  bool serve = false;
  bool shell_pty = false;
  std::string shell_serial, shell_socket;
  std::string params;
  std::string record_root;
  bool help = false;
};

Options parse_options(int argc, const char* const* argv);
std::string usage();

}  // namespace nearfar::firmware
