#include "firmware/mixed_devices.hpp"

#include <time.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <stdexcept>

#include "firmware/rt/threads.hpp"

namespace nearfar::firmware {
namespace {
constexpr std::int64_t kMs = 1'000'000;
const char* const kDeviceNames[2] = {"laser", "drive"};
}  // namespace

sim::WireParams mixed_wire_params(const RobotConfig& config) {
  sim::WireParams w;
  w.laser = true;
  w.drive = true;
  const DriveDeviceConfig& d = config.devices.drive;
  w.drive_params.left_node_id = d.left_node_id;
  w.drive_params.right_node_id = d.right_node_id;
  w.drive_params.right_inverted = d.right_inverted;
  w.drive_params.counts_per_m = d.counts_per_m;
  return w;
}

linux_hal::UrgScannerParams urg_scanner_params(const RobotConfig& config, const std::string& path) {
  const LaserDeviceConfig& l = config.devices.laser;
  linux_hal::UrgScannerParams p;
  p.driver.serial.path = path;
  p.driver.serial.baud = l.baud;
  // Back on within 2 s of a replug: the reopen backoff stays well below that.
  p.driver.serial.max_backoff_ns = 500 * kMs;
  p.driver.first_step = l.first_step;
  p.driver.last_step = l.last_step;
  p.driver.cluster = l.cluster;
  p.driver.reply_timeout_ns = l.reply_timeout_ns;
  p.driver.scan_timeout_ns = l.scan_timeout_ns;
  p.mount = config.sim.laser.mount;
  p.range_max_m = static_cast<float>(l.range_max_m);
  return p;
}

linux_hal::CanDriveParams can_drive_params(const RobotConfig& config) {
  const DriveDeviceConfig& d = config.devices.drive;
  const sim::DriveParams& g = config.sim.drive;
  linux_hal::CanDriveParams p;
  drivers::can::MasterConfig& m = p.master;
  m.master_node_id = static_cast<std::uint8_t>(d.master_node_id);
  m.left = {static_cast<std::uint8_t>(d.left_node_id), false};
  m.right = {static_cast<std::uint8_t>(d.right_node_id), d.right_inverted};
  m.counts_per_m = d.counts_per_m;
  m.max_speed_mps = g.max_speed_mps;
  m.acceleration_mps2 = g.max_accel_mps2;
  m.deceleration_mps2 = g.max_accel_mps2;
  m.quick_stop_deceleration_mps2 = g.quick_stop_decel_mps2;
  m.cycle_period_ns = d.cycle_ns;
  m.master_heartbeat_period_ns = d.heartbeat_ns;
  m.drive_heartbeat_period_ns = d.heartbeat_ns;
  m.drive_heartbeat_timeout_ns = d.heartbeat_timeout_ns;
  m.drive_consumer_time_ns = d.heartbeat_timeout_ns;
  m.sdo_timeout_ns = d.sdo_timeout_ns;
  p.limits = {g.track_m, g.max_speed_mps, g.max_accel_mps2};
  return p;
}

namespace {

void laser_line(const linux_hal::UrgScanner& laser, char* line, std::size_t size) {
  const auto& ls = laser.driver().stats();
  std::snprintf(
      line, size,
      "laser driver: %llu scans, %llu bring-ups, %llu losses (%llu unplugs, %llu scan "
      "timeouts), %llu framing errors (%llu checksum), %llu reply timeouts",
      static_cast<unsigned long long>(ls.scans), static_cast<unsigned long long>(ls.bring_ups),
      static_cast<unsigned long long>(ls.losses), static_cast<unsigned long long>(ls.port_losses),
      static_cast<unsigned long long>(ls.scan_timeouts),
      static_cast<unsigned long long>(ls.framing_errors),
      static_cast<unsigned long long>(ls.checksum_errors),
      static_cast<unsigned long long>(ls.reply_timeouts));
}

void drive_line(const linux_hal::CanDriveBase& drive, char* line, std::size_t size) {
  const auto& ms = drive.master().stats();
  std::snprintf(
      line, size,
      "drive master: %.*s, %llu cycles, %llu TPDOs, %llu EMCYs, %llu heartbeat losses, "
      "%llu SDO timeouts, %llu commands ignored, %llu command timeouts",
      static_cast<int>(to_string(drive.master().state()).size()),
      to_string(drive.master().state()).data(), static_cast<unsigned long long>(ms.cycles),
      static_cast<unsigned long long>(ms.tpdos), static_cast<unsigned long long>(ms.emcys),
      static_cast<unsigned long long>(ms.heartbeat_losses),
      static_cast<unsigned long long>(ms.sdo_timeouts),
      static_cast<unsigned long long>(drive.commands_ignored()),
      static_cast<unsigned long long>(drive.command_timeouts()));
}

}  // namespace

std::string laser_report(const linux_hal::UrgScanner& laser) {
  char line[320];
  laser_line(laser, line, sizeof line);
  return line;
}

std::string drive_report(const linux_hal::CanDriveBase& drive) {
  char line[320];
  drive_line(drive, line, sizeof line);
  return line;
}

void DriverCounters::publish(const linux_hal::UrgScanner& laser, std::int64_t now_ns) {
  if (now_ns < next_laser_ns_) return;
  next_laser_ns_ = now_ns + 200 * kMs;
  Line l;
  laser_line(laser, l.text.data(), l.text.size());
  laser_.store(l);
}

void DriverCounters::publish(const linux_hal::CanDriveBase& drive, std::int64_t now_ns) {
  if (now_ns < next_drive_ns_) return;
  next_drive_ns_ = now_ns + 200 * kMs;
  Line l;
  drive_line(drive, l.text.data(), l.text.size());
  drive_.store(l);
}

std::string DriverCounters::text() const {
  std::string out;
  Line l;
  if (laser_.try_load(l) && l.text[0]) out += std::string(l.text.data()) + "\n";
  if (drive_.try_load(l) && l.text[0]) out += std::string(l.text.data()) + "\n";
  return out;
}

MixedDevices::MixedDevices(sim::SimRobot& robot, const RobotConfig& config,
                           const std::string& can_log)
    : robot_(robot), iface_(config.devices.drive.interface) {
  const std::string path = robot.laser_device();
  drivers::can::InprocBus* bus = robot.can_bus();
  if (path.empty() || !bus)
    throw std::runtime_error("--hal mixed: the simulator has no emulated laser or CAN bus");
  hal::Clock& clock = robot.clock();
  if (clock.lockstep())
    clock_ = [this] { return now_.load(std::memory_order_relaxed); };
  else
    clock_ = [&clock] { return clock.now_ns(); };
  laser_ = std::make_unique<linux_hal::UrgScanner>(urg_scanner_params(config, path), clock_);
  drive_ = std::make_unique<linux_hal::CanDriveBase>(bus->attach(), can_drive_params(config));
  if (!can_log.empty()) {
    std::string why;
    log_fd_ = drivers::can::LogWriter::open_append(can_log, &why);
    if (log_fd_ < 0) throw std::runtime_error(why);
    log_ = std::make_unique<drivers::can::LogWriter>(log_fd_);
    tap_ = &bus->attach(16384);
    timespec wall{};
    clock_gettime(CLOCK_REALTIME, &wall);
    log_epoch_ns_ =
        static_cast<std::int64_t>(wall.tv_sec) * 1'000'000'000 + wall.tv_nsec - clock.now_ns();
  }
}

MixedDevices::~MixedDevices() {
  stop();
  drain_log();
  log_.reset();  // flushes
  if (log_fd_ >= 0) ::close(log_fd_);
}

void MixedDevices::watch(History& h, const hal::DeviceStatus& s, std::int64_t now_ns) {
  if (s.health == h.last) return;
  h.last = s.health;
  if (h.count < h.changes.size()) h.changes[h.count++] = {now_ns, s};
}

void MixedDevices::pump_laser(int wait_ms) {
  laser_->pump(wait_ms);
  const std::int64_t now = clock_();
  watch(history_[0], laser_->status(), now);
  counters_.publish(*laser_, now);
}

void MixedDevices::pump_drive(std::int64_t now_ns) {
  drive_->pump(now_ns);
  watch(history_[1], drive_->status(), now_ns);
  counters_.publish(*drive_, now_ns);
}

void MixedDevices::drain_log() {
  if (!tap_ || !log_) return;
  drivers::can::Frame f;
  while (tap_->receive(f)) log_->append(f, iface_, f.stamp_ns + log_epoch_ns_);
  log_->flush();
}

void MixedDevices::start() {
  if (running_.exchange(true)) return;
  if (robot_.clock().lockstep()) {
    // Every physics step, after the emulators have had theirs: the drivers see the bytes and
    // frames of this step at the latest one step later, as a 5 ms I/O thread would.
    const std::int64_t dt = static_cast<std::int64_t>(robot_.params().physics_dt_s * 1e9);
    robot_.add_periodic(dt, [this](std::int64_t t) {
      now_.store(t, std::memory_order_relaxed);
      pump_laser(0);
      pump_drive(t);
      if (tap_ && tap_->pending() > 8192) drain_log();
    });
    return;
  }
  laser_io_ = std::thread([this] {
    rt::apply_thread_spec("devio");
    while (running_.load()) pump_laser(5);
  });
  can_io_ = std::thread([this] {
    rt::apply_thread_spec("devio");
    hal::Clock& clock = robot_.clock();
    std::int64_t next = clock.now_ns();
    while (running_.load()) {
      pump_drive(clock.now_ns());
      next += 2 * kMs;
      clock.sleep_until(next);
    }
  });
  if (tap_)
    logger_ = std::thread([this] {
      rt::apply_thread_spec("recorder");
      while (running_.load()) {
        drain_log();
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
    });
}

void MixedDevices::stop() {
  if (!running_.exchange(false)) return;
  for (std::thread* t : {&laser_io_, &can_io_, &logger_})
    if (t->joinable()) t->join();
}

void MixedDevices::report_into(std::vector<std::string>& events) const {
  char line[256];
  for (std::size_t d = 0; d < history_.size(); ++d) {
    const History& h = history_[d];
    for (std::size_t i = 0; i < h.count; ++i) {
      const Change& c = h.changes[i];
      const std::string_view detail = c.status.detail_view();
      std::snprintf(line, sizeof line, "%.3f s %s: %s%s%.*s%s", static_cast<double>(c.t_ns) * 1e-9,
                    kDeviceNames[d], std::string(to_string(c.status.health)).c_str(),
                    detail.empty() ? "" : " (", static_cast<int>(detail.size()), detail.data(),
                    detail.empty() ? "" : ")");
      events.emplace_back(line);
    }
  }
  events.push_back(laser_report(*laser_));
  events.push_back(drive_report(*drive_));
  if (log_) {
    const auto& w = log_->stats();
    std::snprintf(line, sizeof line, "can log: %llu frames written, %llu dropped",
                  static_cast<unsigned long long>(w.lines_written),
                  static_cast<unsigned long long>(w.lines_dropped + tap_->stats().dropped_rx));
    events.emplace_back(line);
  }
}

}  // namespace nearfar::firmware
