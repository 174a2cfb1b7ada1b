#pragma once
// The non-real-time side of a run, shared by every backend: the diagnostics shell on its
// endpoints, the parameter store, operator-started recording, systemd notification (READY,
// WATCHDOG through the supervisor, STATUS, STOPPING), SIGTERM/SIGINT, and the shell's reboot
// request. The composition roots (run_fast, linux_main) build one next to the loop.
#include <atomic>
#include <functional>
#include <memory>
#include <string>

#include "firmware/operator_link.hpp"
#include "firmware/options.hpp"
#include "firmware/record_control.hpp"
#include "firmware/recorder_slot.hpp"
#include "firmware/robot_config.hpp"
#include "firmware/service/sd_notify.hpp"
#include "firmware/service/watchdog_feeder.hpp"
#include "firmware/shell/shell.hpp"
#include "firmware/shell/shell_server.hpp"
#include "firmware/supervisor.hpp"

namespace nearfar::firmware {

// Exit code of a run that ended because the operator asked for a reboot: systemd restarts it.
inline constexpr int kRebootExitCode = 3;

// SIGTERM / SIGINT set a flag that every run's stop condition reads (installed once).
void install_stop_signals();
bool stop_signalled();

struct OperatorSideParams {
  std::string hal;          // "sim", "mixed", "linux"
  RecorderConfig recorder;  // for `record start` (dir ignored)
  const hal::Clock* clock = nullptr;
  std::function<std::string()> driver_counters;
};

class OperatorSide {
 public:
  // Throws std::runtime_error naming a shell endpoint that cannot be opened.
  OperatorSide(const Options& options, const RobotConfig& config, OperatorSideParams params);
  ~OperatorSide();

  OperatorLink& link() { return link_; }
  RecorderSlot& recorder_slot() { return slot_; }
  // Under --serve: the supervisor sends READY=1 and WATCHDOG=1 (see Supervisor::attach_service).
  void attach(Supervisor& sup);
  void start();  // the shell's thread
  void stop();   // STOPPING=1, the shell's thread joined, an operator recording stopped
  // The loop's stop condition: a signal, or a reboot from the shell.
  bool should_stop() const { return stop_signalled() || reboot_.load(); }
  bool reboot_requested() const { return reboot_.load(); }
  void status(const std::string& text);  // STATUS= for systemctl status
  const std::string& pty_path() const;

 private:
  bool serve_;
  OperatorLink link_;
  RecorderSlot slot_;
  service::ServiceNotifier notifier_;
  std::unique_ptr<service::WatchdogFeeder> feeder_;
  std::unique_ptr<shell::ParamStore> params_;
  std::unique_ptr<RecordControl> record_;
  std::unique_ptr<shell::Shell> shell_;
  std::unique_ptr<shell::ShellServer> server_;
  std::atomic<bool> reboot_{false};
  bool stopped_ = false;
  std::string no_pty_;
};

}  // namespace nearfar::firmware
