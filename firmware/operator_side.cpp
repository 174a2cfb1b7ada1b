#include "firmware/operator_side.hpp"

#include <csignal>
#include <cstdio>

#include "firmware/service/log.hpp"

#ifndef NEARFAR_VERSION
#define NEARFAR_VERSION "unknown"
#endif

namespace nearfar::firmware {
namespace {

std::atomic<bool> g_stop{false};
extern "C" void on_stop_signal(int) {
  g_stop.store(true);
}

}  // namespace

void install_stop_signals() {
  struct sigaction sa {};
  sa.sa_handler = on_stop_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
  // A shell client that hangs up must not kill the firmware.
  std::signal(SIGPIPE, SIG_IGN);
}

bool stop_signalled() {
  return g_stop.load(std::memory_order_relaxed);
}

OperatorSide::OperatorSide(const Options& options, const RobotConfig& config,
                           OperatorSideParams params)
    : serve_(options.serve), notifier_(service::ServiceNotifier::from_environment()) {
  install_stop_signals();
  if (serve_ && notifier_.watchdog_usec() > 0) {
    // Petting at half the period leaves a whole half for one late supervisor pass.
    feeder_ = std::make_unique<service::WatchdogFeeder>(service::WatchdogFeederParams{
        notifier_.watchdog_usec() * 1000 / 2, config.supervisor_timeout_ns});
  }
  params_ = std::make_unique<shell::ParamStore>(config, options.params);
  if (params.clock)
    record_ =
        std::make_unique<RecordControl>(params.recorder, options.record_root, *params.clock, slot_);
  const bool any_endpoint =
      options.shell_pty || !options.shell_serial.empty() || !options.shell_socket.empty();
  if (!any_endpoint) return;
  shell::ShellServices sv;
  sv.link = &link_;
  sv.params = params_.get();
  sv.log = &service::Log::process();
  if (RecordControl* rec = record_.get()) {
    sv.record.start = [rec](std::string& m) { return rec->start(m); };
    sv.record.stop = [rec](std::string& m) { return rec->stop(m); };
    sv.record.status = [rec] { return rec->status(); };
  }
  sv.reboot = [this] { reboot_.store(true); };
  sv.driver_counters = std::move(params.driver_counters);
  sv.version = NEARFAR_VERSION;
  sv.hal = params.hal;
  sv.config = config.shell;
  shell_ = std::make_unique<shell::Shell>(std::move(sv));
  shell::ShellEndpoints ep;
  ep.pty = options.shell_pty;
  ep.serial = options.shell_serial;
  ep.serial_baud = config.shell.serial_baud;
  ep.socket_path = options.shell_socket;
  server_ = std::make_unique<shell::ShellServer>(*shell_, ep);
  if (options.shell_pty) {
    std::printf("shell pty: %s\n", server_->pty_path().c_str());
    std::fflush(stdout);
  }
}

OperatorSide::~OperatorSide() {
  stop();
}

void OperatorSide::attach(Supervisor& sup) {
  if (serve_) sup.attach_service(&notifier_, feeder_.get());
}

void OperatorSide::start() {
  if (server_) server_->start();
}

void OperatorSide::stop() {
  if (stopped_) return;
  stopped_ = true;
  if (serve_) notifier_.stopping();
  if (server_) server_->stop();
  if (record_ && record_->active()) {
    std::string msg;
    record_->stop(msg);
    service::Log::process().write(service::Level::notice, "recorder", msg);
  }
}

void OperatorSide::status(const std::string& text) {
  if (serve_) notifier_.status(text);
}

const std::string& OperatorSide::pty_path() const {
  return server_ ? server_->pty_path() : no_pty_;
}

}  // namespace nearfar::firmware
