#include "drivers/can/cia402_master.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace nearfar::drivers::can {

namespace {

constexpr std::int64_t kMsNs = 1'000'000;

[[noreturn]] void bad(const char* field, const char* rule) {
  throw std::invalid_argument(std::string("MasterConfig.") + field + " " + rule);
}

void check_ms(std::int64_t ns, const char* field) {
  if (ns <= 0 || ns % kMsNs != 0 || ns / kMsNs > 65535)
    bad(field, "must be a whole number of milliseconds, 1..65535 ms");
}

void check_rate(double v, double counts_per_m, double max_counts, const char* field) {
  if (!std::isfinite(v) || v <= 0) bad(field, "must be finite and > 0");
  const double counts = std::round(v * counts_per_m);
  if (counts < 1 || counts > max_counts)
    bad(field, "times counts_per_m must round to 1..the drive object's range");
}

std::uint32_t counts(double v, double counts_per_m) {
  return static_cast<std::uint32_t>(std::llround(v * counts_per_m));
}

}  // namespace

void validate(const MasterConfig& c) {
  if (!is_node_id(c.master_node_id)) bad("master_node_id", "must be 1..127");
  if (!is_node_id(c.left.node_id)) bad("left.node_id", "must be 1..127");
  if (!is_node_id(c.right.node_id)) bad("right.node_id", "must be 1..127");
  if (c.left.node_id == c.right.node_id) bad("right.node_id", "must differ from left.node_id");
  if (c.master_node_id == c.left.node_id || c.master_node_id == c.right.node_id)
    bad("master_node_id", "must differ from the drives' node ids");
  if (!std::isfinite(c.counts_per_m) || c.counts_per_m <= 0)
    bad("counts_per_m", "must be finite and > 0 (drive counts per metre of wheel surface)");
  check_rate(c.max_speed_mps, c.counts_per_m, std::numeric_limits<std::int32_t>::max(),
             "max_speed_mps");
  const double u32 = std::numeric_limits<std::uint32_t>::max();
  check_rate(c.acceleration_mps2, c.counts_per_m, u32, "acceleration_mps2");
  check_rate(c.deceleration_mps2, c.counts_per_m, u32, "deceleration_mps2");
  check_rate(c.quick_stop_deceleration_mps2, c.counts_per_m, u32, "quick_stop_deceleration_mps2");
  if (c.cycle_period_ns <= 0) bad("cycle_period_ns", "must be > 0");
  if (c.master_heartbeat_period_ns <= 0) bad("master_heartbeat_period_ns", "must be > 0");
  check_ms(c.drive_heartbeat_period_ns, "drive_heartbeat_period_ns");
  if (c.drive_heartbeat_timeout_ns <= c.drive_heartbeat_period_ns)
    bad("drive_heartbeat_timeout_ns", "must exceed drive_heartbeat_period_ns");
  check_ms(c.drive_consumer_time_ns, "drive_consumer_time_ns");
  if (c.drive_consumer_time_ns <= c.master_heartbeat_period_ns)
    bad("drive_consumer_time_ns", "must exceed master_heartbeat_period_ns");
  if (c.sdo_timeout_ns <= 0) bad("sdo_timeout_ns", "must be > 0");
  if (c.sdo_retries < 0 || c.sdo_retries > 10) bad("sdo_retries", "must be 0..10");
  if (c.boot_timeout_ns <= 0) bad("boot_timeout_ns", "must be > 0");
  if (c.step_timeout_ns <= c.cycle_period_ns)
    bad("step_timeout_ns", "must exceed cycle_period_ns (a step needs a cycle)");
}

// ---- Names ----

std::string_view to_string(MasterState s) noexcept {
  switch (s) {
    case MasterState::idle:
      return "idle";
    case MasterState::booting:
      return "booting";
    case MasterState::configuring:
      return "configuring";
    case MasterState::enabling:
      return "enabling";
    case MasterState::operational:
      return "operational";
    case MasterState::quick_stopped:
      return "quick stopped";
    case MasterState::disabled:
      return "disabled";
    case MasterState::fault:
      return "fault";
  }
  return "?";
}

std::string_view to_string(FaultKind k) noexcept {
  switch (k) {
    case FaultKind::none:
      return "none";
    case FaultKind::boot_timeout:
      return "boot-up timeout";
    case FaultKind::sdo_timeout:
      return "SDO timeout";
    case FaultKind::sdo_abort:
      return "SDO abort";
    case FaultKind::not_cia402:
      return "not a CiA 402 device";
    case FaultKind::enable_timeout:
      return "enable step timeout";
    case FaultKind::drive_fault:
      return "drive fault";
    case FaultKind::drive_left_enabled:
      return "drive left operation enabled";
    case FaultKind::drive_left_operational:
      return "drive left NMT operational";
    case FaultKind::drive_rebooted:
      return "drive rebooted";
    case FaultKind::heartbeat_lost:
      return "heartbeat lost";
    case FaultKind::bus_off:
      return "bus-off";
  }
  return "?";
}

std::string_view to_string(EnableStep s) noexcept {
  switch (s) {
    case EnableStep::wait_status:
      return "wait for statusword";
    case EnableStep::fault_reset:
      return "fault reset";
    case EnableStep::disable_voltage:
      return "disable voltage";
    case EnableStep::shutdown:
      return "shutdown";
    case EnableStep::switch_on:
      return "switch on";
    case EnableStep::enable_operation:
      return "enable operation";
    case EnableStep::done:
      return "done";
  }
  return "?";
}

FixedText& FixedText::add(std::string_view s) noexcept {
  for (char c : s) {
    if (size_ == buf_.size()) break;
    buf_[size_++] = c;
  }
  return *this;
}

FixedText& FixedText::add_dec(std::int64_t v) noexcept {
  char tmp[24];
  int n = 0;
  const bool neg = v < 0;
  std::uint64_t u = neg ? 0 - static_cast<std::uint64_t>(v) : static_cast<std::uint64_t>(v);
  do {
    tmp[n++] = static_cast<char>('0' + u % 10);
    u /= 10;
  } while (u != 0);
  if (neg) add("-");
  while (n > 0) add(std::string_view(&tmp[--n], 1));
  return *this;
}

FixedText& FixedText::add_hex(std::uint32_t v, int digits) noexcept {
  add("0x");
  for (int i = digits - 1; i >= 0; --i)
    add(std::string_view(&"0123456789ABCDEF"[(v >> (4 * i)) & 0xF], 1));
  return *this;
}

// ---- Construction ----

Cia402Master::Cia402Master(Transport& bus, const MasterConfig& config)
    : bus_(bus), config_(config) {
  validate(config);
  const DriveConfig cfgs[2] = {config.left, config.right};
  for (std::size_t i = 0; i < drives_.size(); ++i) {
    Drive& dr = drives_[i];
    dr.cfg = cfgs[i];
    dr.name = i == 0 ? "left" : "right";
    dr.sign = dr.cfg.inverted ? -1 : 1;
    dr.view.node_id = dr.cfg.node_id;
    build_jobs(dr);
  }
}

void Cia402Master::build_jobs(Drive& dr) const {
  const std::uint8_t id = dr.cfg.node_id;
  std::size_t n = 0;
  auto w = [&](std::uint16_t index, std::uint8_t sub, std::uint32_t value, std::uint8_t size) {
    dr.jobs[n++] = SdoJob{false, index, sub, value, size};
  };
  dr.jobs[n++] = SdoJob{true, kObjDeviceType, 0, 0, 0};
  w(kObjProducerHeartbeat, 0, static_cast<std::uint32_t>(config_.drive_heartbeat_period_ns / kMsNs),
    2);
  w(kObjConsumerHeartbeat, 1,
    consumer_heartbeat_entry(config_.master_node_id,
                             static_cast<std::uint16_t>(config_.drive_consumer_time_ns / kMsNs)),
    4);
  w(kObjModesOfOperation, 0, static_cast<std::uint32_t>(OperationMode::profile_velocity), 1);
  w(kObjProfileAcceleration, 0, counts(config_.acceleration_mps2, config_.counts_per_m), 4);
  w(kObjProfileDeceleration, 0, counts(config_.deceleration_mps2, config_.counts_per_m), 4);
  w(kObjQuickStopDeceleration, 0,
    counts(config_.quick_stop_deceleration_mps2, config_.counts_per_m), 4);
  struct Map {
    std::uint16_t comm, map;
    std::uint32_t cob;
    std::uint8_t type;
    std::uint32_t entries[2];
    std::uint8_t count;
  };
  const Map maps[3] = {
      {kObjRpdoComm,
       kObjRpdoMap,
       kCobRpdo1 + id,
       kPdoEventDriven,
       {pdo_map_entry(kObjControlword, 0, 16), pdo_map_entry(kObjTargetVelocity, 0, 32)},
       2},
      {kObjTpdoComm,
       kObjTpdoMap,
       kCobTpdo1 + id,
       kPdoSyncEvery,
       {pdo_map_entry(kObjStatusword, 0, 16), pdo_map_entry(kObjVelocityActual, 0, 32)},
       2},
      {kObjTpdoComm + 1,
       kObjTpdoMap + 1,
       kCobTpdo2 + id,
       kPdoSyncEvery,
       {pdo_map_entry(kObjPositionActual, 0, 32), 0},
       1},
  };
  for (const Map& m : maps) {
    w(m.comm, 1, kPdoCobInvalid | m.cob, 4);
    w(m.comm, 2, m.type, 1);
    w(m.map, 0, 0, 1);
    for (std::uint8_t e = 0; e < m.count; ++e) w(m.map, e + 1, m.entries[e], 4);
    w(m.map, 0, m.count, 1);
    w(m.comm, 1, m.cob, 4);
  }
  // The PDOs not used must not talk (drives ship with some of them valid).
  for (std::uint16_t k = 1; k < 4; ++k)
    w(kObjRpdoComm + k, 1, kPdoCobInvalid | (kCobRpdo1 + 0x100u * k + id), 4);
  for (std::uint16_t k = 2; k < 4; ++k)
    w(kObjTpdoComm + k, 1, kPdoCobInvalid | (kCobTpdo1 + 0x100u * k + id), 4);
  dr.job_count = n;
}

// ---- Commands ----

void Cia402Master::start(std::int64_t now_ns) {
  if (started_) hold_both(cw::kQuickStopCmd);  // a restart while driving stops first
  state_ = MasterState::booting;
  started_ = false;
  bring_up_start_ns_ = now_ns;
  fault_kind_ = FaultKind::none;
  fault_code_ = 0;
  fault_detail_.clear();
  for (Drive& dr : drives_) {
    dr.phase = Phase::wait_boot;
    dr.sdo_waiting = false;
    dr.hb_monitor = dr.hb_lost = dr.hb_operational_seen = false;
    dr.status_since_start = false;
    dr.view.heartbeat_seen = false;
    dr.view.step = EnableStep::wait_status;
    dr.controlword = cw::kDisableVoltage;
    dr.target = 0;
    dr.position_valid = false;  // a rebooted drive restarts its count: re-baseline
    dr.nmt_command = NmtCommand::reset_communication;
    dr.nmt_pending = true;
    send_nmt(dr);
  }
}

bool Cia402Master::command(double left_mps, double right_mps) {
  if (state_ != MasterState::operational) {
    ++stats_.commands_ignored;
    return false;
  }
  const double v[2] = {left_mps, right_mps};
  for (std::size_t i = 0; i < drives_.size(); ++i) {
    double s = v[i];
    if (!std::isfinite(s)) {
      ++stats_.commands_nonfinite;
      s = 0;
    }
    s = std::clamp(s, -config_.max_speed_mps, config_.max_speed_mps);
    drives_[i].target =
        static_cast<std::int32_t>(std::lround(s * config_.counts_per_m)) * drives_[i].sign;
  }
  return true;
}

void Cia402Master::hold_both(std::uint16_t controlword) {
  for (Drive& dr : drives_) {
    dr.controlword = controlword;
    dr.target = 0;
  }
  send_commands();
}

void Cia402Master::quick_stop() {
  if (state_ == MasterState::idle) return;
  hold_both(cw::kQuickStopCmd);
  if (state_ == MasterState::fault) return;
  state_ = MasterState::quick_stopped;
}

void Cia402Master::disable() {
  if (state_ == MasterState::idle) return;
  hold_both(cw::kDisableVoltage);
  if (state_ == MasterState::fault) return;
  state_ = MasterState::disabled;
}

bool Cia402Master::enable(std::int64_t now_ns) {
  if (state_ == MasterState::operational) return true;
  if (state_ != MasterState::quick_stopped && state_ != MasterState::disabled) return false;
  if (!started_) {
    start(now_ns);
  } else {
    begin_enable(now_ns);
  }
  return true;
}

bool Cia402Master::reset_fault(std::int64_t now_ns) {
  if (state_ != MasterState::fault) return false;
  bool full = !started_ || bus_off_;
  switch (fault_kind_) {
    case FaultKind::drive_fault:
    case FaultKind::drive_left_enabled:
    case FaultKind::enable_timeout:
      break;
    default:
      full = true;
  }
  for (const Drive& dr : drives_)
    if (dr.hb_lost || dr.view.nmt_state != NmtState::operational) full = true;
  if (full) {
    start(now_ns);
    return true;
  }
  fault_kind_ = FaultKind::none;
  fault_code_ = 0;
  fault_detail_.clear();
  begin_enable(now_ns);
  return true;
}

void Cia402Master::begin_enable(std::int64_t now_ns) {
  state_ = MasterState::enabling;
  for (Drive& dr : drives_) {
    dr.target = 0;
    dr.emcy_since_enable = 0;
    set_step(dr, EnableStep::wait_status, now_ns);
  }
}

void Cia402Master::set_step(Drive& dr, EnableStep step, std::int64_t now_ns) {
  dr.view.step = step;
  dr.commanded = dr.cycle_since_step = dr.fresh = false;
  dr.step_start_ns = now_ns;
}

double Cia402Master::travel_m(Side side) const noexcept {
  const Drive& dr = d(side);
  return dr.sign * static_cast<double>(dr.travel_counts) / config_.counts_per_m;
}

double Cia402Master::speed_mps(Side side) const noexcept {
  const Drive& dr = d(side);
  return dr.sign * static_cast<double>(dr.view.velocity_actual) / config_.counts_per_m;
}

// ---- Sending ----

SendResult Cia402Master::send(const Frame& frame) {
  const SendResult r = bus_.send(frame);
  if (r == SendResult::queue_full) ++stats_.tx_queue_full;
  if (r == SendResult::bus_down) {
    ++stats_.tx_bus_down;
    enter_bus_off();
  }
  return r;
}

void Cia402Master::send_nmt(Drive& dr) {
  if (bus_off_) return;
  const SendResult r = send(encode_nmt(dr.nmt_command, dr.cfg.node_id));
  dr.nmt_pending = r == SendResult::queue_full;
}

void Cia402Master::send_sdo(Drive& dr, std::int64_t now_ns) {
  const SdoJob& j = dr.jobs[dr.job];
  const std::uint8_t id = dr.cfg.node_id;
  // A refused request is not resent at once: the timeout retries it, like a lost one.
  send(j.upload ? encode_sdo_upload_request(id, j.index, j.sub)
                : encode_sdo_download_request(id, j.index, j.sub, j.value, j.size));
  dr.sdo_waiting = true;
  dr.sdo_deadline_ns = now_ns + config_.sdo_timeout_ns;
}

unsigned Cia402Master::send_commands() {
  unsigned sent = 0;
  for (std::size_t i = 0; i < drives_.size() && started_ && !bus_off_; ++i) {
    const Drive& dr = drives_[i];
    const Frame f = encode_drive_command(dr.cfg.node_id, {dr.controlword, dr.target});
    if (send(f) == SendResult::sent) sent |= 1u << i;
  }
  return sent;
}

void Cia402Master::send_cycle(std::int64_t now_ns) {
  if (!started_ || bus_off_ || now_ns < next_cycle_ns_) return;
  next_cycle_ns_ += config_.cycle_period_ns;
  if (next_cycle_ns_ <= now_ns) next_cycle_ns_ = now_ns + config_.cycle_period_ns;
  ++stats_.cycles;
  const unsigned sent = send_commands();
  if (bus_off_ || send(encode_sync()) != SendResult::sent) return;
  // A TPDO answering this SYNC reflects the controlword just sent: the enable steps wait for
  // one (an RPDO sent between cycles would not guarantee that).
  for (std::size_t i = 0; i < drives_.size(); ++i)
    if (sent & (1u << i)) drives_[i].cycle_since_step = true;
}

// ---- Faults ----

FixedText& Cia402Master::detail_for(const Drive& dr) {
  return fault_detail_.add("node ").add_dec(dr.cfg.node_id).add(" (").add(dr.name).add(")");
}

void Cia402Master::fail(FaultKind kind, std::uint32_t code, const Drive* dr) {
  hold_both(cw::kQuickStopCmd);              // both drives, now
  if (state_ == MasterState::fault) return;  // the first fault is the one to report
  latch(kind, code, dr);
}

void Cia402Master::latch(FaultKind kind, std::uint32_t code, const Drive* dr) {
  state_ = MasterState::fault;
  fault_kind_ = kind;
  fault_code_ = code;
  fault_node_ = dr ? dr->cfg.node_id : 0;
  fault_detail_.clear();
  FixedText& t = fault_detail_;
  switch (kind) {
    case FaultKind::boot_timeout:
      t.add("boot-up timed out: no boot-up heartbeat from ");
      detail_for(*dr).add(" within ").add_dec(config_.boot_timeout_ns / kMsNs).add(" ms");
      break;
    case FaultKind::sdo_timeout:
    case FaultKind::sdo_abort: {
      const SdoJob& j = dr->jobs[dr->job];
      if (kind == FaultKind::sdo_timeout) {
        t.add("SDO timeout ");
      } else {
        t.add("SDO abort ").add_hex(code, 8).add(" (");
        t.add(sdo_abort_name(static_cast<SdoAbortCode>(code))).add(") ");
      }
      t.add(j.upload ? "reading " : "writing ").add_hex(j.index, 4).add(":");
      t.add_hex(j.sub, 2).add(" on ");
      detail_for(*dr);
      if (kind == FaultKind::sdo_timeout) t.add(" after ").add_dec(dr->attempt + 1).add(" tries");
      break;
    }
    case FaultKind::not_cia402:
      detail_for(*dr).add(" is not a CiA 402 device (0x1000 = ").add_hex(code, 8).add(")");
      break;
    case FaultKind::enable_timeout:
      t.add("enable step '").add(to_string(dr->view.step)).add("' timed out on ");
      detail_for(*dr).add(": stuck in '").add(to_string(dr->view.state)).add("' (statusword ");
      t.add_hex(dr->view.statusword, 4).add(")");
      if (!dr->status_since_start) t.add(", no TPDO since NMT start");
      break;
    case FaultKind::drive_fault:
      t.add("drive fault on ");
      detail_for(*dr);
      if (code != 0) {
        t.add(": EMCY ")
            .add_hex(code, 4)
            .add(" (")
            .add(emcy_code_name(static_cast<std::uint16_t>(code)))
            .add(")");
      } else {
        t.add(": statusword ").add_hex(dr->view.statusword, 4).add(" shows fault");
      }
      break;
    case FaultKind::drive_left_enabled:
      detail_for(*dr).add(" left operation enabled: now '").add(to_string(dr->view.state)).add("'");
      break;
    case FaultKind::drive_left_operational:
      detail_for(*dr).add(" left NMT operational: now ");
      t.add(to_string(static_cast<NmtState>(code)));
      break;
    case FaultKind::drive_rebooted:
      detail_for(*dr).add(" rebooted (boot-up heartbeat)");
      break;
    case FaultKind::heartbeat_lost:
      t.add("heartbeat lost: ");
      detail_for(*dr).add(" silent for more than ");
      t.add_dec(config_.drive_heartbeat_timeout_ns / kMsNs).add(" ms");
      break;
    case FaultKind::bus_off:
      t.add("bus-off");
      break;
    case FaultKind::none:
      break;
  }
}

void Cia402Master::enter_bus_off() {
  if (bus_off_) return;
  bus_off_ = true;  // first: fail() sends quick stops, which would come back here
  ++stats_.bus_offs;
  if (state_ == MasterState::idle) return;
  // A fault already latched stays latched (and wants reset_fault); otherwise the bring-up
  // runs again by itself once the bus is back.
  recover_by_itself_ = state_ != MasterState::fault;
  fail(FaultKind::bus_off, 0, nullptr);
}

void Cia402Master::recover(std::int64_t now_ns) {
  bus_off_ = false;
  ++stats_.bus_recoveries;
  for (Drive& dr : drives_) dr.hb_ref_ns = now_ns;  // nobody could beat during bus-off
  if (state_ == MasterState::idle) return;
  if (recover_by_itself_) {
    start(now_ns);
  } else {
    started_ = false;  // the drives' NMT states are unknown: reset_fault runs the bring-up
  }
}

// ---- Step ----

void Cia402Master::step(std::int64_t now_ns) {
  Frame f;
  while (bus_.receive(f)) handle(f, now_ns);
  if (!heartbeat_started_) {
    heartbeat_started_ = true;
    next_heartbeat_ns_ = now_ns;
  }
  if (now_ns >= next_heartbeat_ns_) {
    next_heartbeat_ns_ += config_.master_heartbeat_period_ns;
    if (next_heartbeat_ns_ <= now_ns)
      next_heartbeat_ns_ = now_ns + config_.master_heartbeat_period_ns;
    const NmtState own =
        state_ == MasterState::idle ? NmtState::pre_operational : NmtState::operational;
    send(encode_heartbeat(config_.master_node_id, own));
  }
  if (bus_off_) return;
  for (Drive& dr : drives_)
    if (dr.nmt_pending) send_nmt(dr);
  check_timeouts(now_ns);
  advance_bring_up(now_ns);
  if (state_ == MasterState::enabling) {
    for (Drive& dr : drives_)
      if (state_ == MasterState::enabling) advance_enable(dr, now_ns);
    if (state_ == MasterState::enabling && drives_[0].view.step == EnableStep::done &&
        drives_[1].view.step == EnableStep::done)
      state_ = MasterState::operational;
  }
  send_cycle(now_ns);
}

void Cia402Master::handle(const Frame& f, std::int64_t now_ns) {
  if (f.error) {
    on_error_frame(f, now_ns);
    return;
  }
  if (bus_off_) {  // traffic flows again
    recover(now_ns);
    return;
  }
  if (f.rtr || f.extended) return;
  const std::int64_t stamp = f.stamp_ns != 0 ? f.stamp_ns : now_ns;
  for (Drive& dr : drives_) {
    const std::uint32_t id = dr.cfg.node_id;
    bool ok = true;
    if (f.id == kCobHeartbeat + id) {
      const auto m = decode_heartbeat(f);
      if ((ok = m.ok())) on_heartbeat(dr, m.value, now_ns);
    } else if (f.id == kCobEmcy + id) {
      const auto m = decode_emcy(f);
      if ((ok = m.ok())) on_emcy(dr, m.value);
    } else if (f.id == kCobSdoResponse + id) {
      const auto m = decode_sdo_response(f);
      if ((ok = m.ok())) on_sdo(dr, m.value, now_ns);
    } else if (f.id == kCobTpdo1 + id) {
      const auto m = decode_drive_status(f, dr.cfg.node_id);
      if ((ok = m.ok())) on_status(dr, m.value, stamp);
    } else if (f.id == kCobTpdo2 + id) {
      const auto m = decode_drive_position(f, dr.cfg.node_id);
      if ((ok = m.ok())) on_position(dr, m.value, stamp);
    } else {
      continue;
    }
    if (!ok) ++stats_.bad_frames;
    return;
  }
}

void Cia402Master::on_error_frame(const Frame& f, std::int64_t now_ns) {
  ++stats_.error_frames;
  if ((f.id & kErrCrtl) && (f.data[1] & (kCrtlRxOverflow | kCrtlTxOverflow)))
    ++stats_.crtl_overflows;
  if (f.id & kErrBusOff) enter_bus_off();
  if ((f.id & kErrRestarted) && bus_off_) recover(now_ns);
}

void Cia402Master::on_heartbeat(Drive& dr, const Heartbeat& hb, std::int64_t now_ns) {
  dr.view.nmt_state = hb.state;
  dr.view.last_heartbeat_ns = now_ns;
  dr.hb_ref_ns = now_ns;
  const bool bringing_up = state_ == MasterState::booting || state_ == MasterState::configuring;
  if (hb.state == NmtState::boot_up) {
    dr.hb_monitor = false;  // its 0x1017 is back to the default
    if (dr.phase == Phase::started) {
      fail(FaultKind::drive_rebooted, 0, &dr);
    } else if (dr.phase != Phase::idle && bringing_up) {
      // Booted (again): configure from the top; a reset it reports needs no resending.
      dr.nmt_pending = false;
      dr.phase = Phase::configuring;
      dr.job = 0;
      dr.attempt = 0;
      send_sdo(dr, now_ns);
    }
    return;
  }
  if (!dr.hb_lost) dr.view.heartbeat_seen = true;
  if (dr.phase != Phase::started || state_ == MasterState::fault) return;
  // Until the drive has reported operational once, an older heartbeat may still be in flight.
  if (hb.state == NmtState::operational) {
    dr.hb_operational_seen = true;
  } else if (dr.hb_operational_seen) {
    fail(FaultKind::drive_left_operational, static_cast<std::uint32_t>(hb.state), &dr);
  }
}

void Cia402Master::on_emcy(Drive& dr, const Emcy& e) {
  ++stats_.emcys;
  dr.view.last_emcy_code = e.code;
  // Error reset, and the communication warnings a drive sends after bus trouble (overrun,
  // error passive, recovered from bus-off), say nothing about its power stage: the
  // statusword and the heartbeat do.
  if (e.code == emcy::kErrorReset || e.code == emcy::kCanOverrun || e.code == emcy::kCanPassive ||
      e.code == emcy::kBusOffRecovered)
    return;
  dr.emcy_since_enable = e.code;
  if (state_ == MasterState::idle) return;
  if (state_ == MasterState::fault && fault_kind_ == FaultKind::drive_fault && fault_code_ == 0 &&
      fault_node_ == dr.cfg.node_id) {
    latch(FaultKind::drive_fault, e.code, &dr);  // the statusword came first: add the code
    return;
  }
  fail(FaultKind::drive_fault, e.code, &dr);
}

void Cia402Master::on_sdo(Drive& dr, const SdoMessage& m, std::int64_t now_ns) {
  const bool bringing_up = state_ == MasterState::booting || state_ == MasterState::configuring;
  if (!dr.sdo_waiting || dr.phase != Phase::configuring || !bringing_up) return;
  const SdoJob& j = dr.jobs[dr.job];
  if (m.index != j.index || m.subindex != j.sub) return;  // a late answer to an older request
  if (m.command == SdoCommand::abort) {
    ++stats_.sdo_aborts;
    dr.sdo_waiting = false;
    fail(FaultKind::sdo_abort, static_cast<std::uint32_t>(m.abort), &dr);
    return;
  }
  if (m.command != (j.upload ? SdoCommand::upload : SdoCommand::download)) return;
  dr.sdo_waiting = false;
  if (j.upload && j.index == kObjDeviceType && (m.value & 0xFFFF) != kDeviceProfile402) {
    fail(FaultKind::not_cia402, m.value, &dr);
    return;
  }
  if (!j.upload && j.index == kObjProducerHeartbeat) {
    dr.hb_monitor = true;  // from now on it must beat
    dr.hb_lost = false;
    dr.hb_ref_ns = now_ns;
  }
  ++dr.job;
  dr.attempt = 0;
  if (dr.job == dr.job_count) {
    dr.phase = Phase::configured;
  } else {
    send_sdo(dr, now_ns);
  }
}

void Cia402Master::on_status(Drive& dr, const DriveStatusPdo& pdo, std::int64_t stamp_ns) {
  ++stats_.tpdos;
  if (stamp_ns > newest_tpdo_ns_) newest_tpdo_ns_ = stamp_ns;
  dr.view.last_tpdo_ns = stamp_ns;
  dr.view.statusword = pdo.statusword;
  dr.view.state = decode_drive_state(pdo.statusword);
  dr.view.velocity_actual = pdo.velocity_actual;
  dr.status_since_start = true;
  if (dr.cycle_since_step) dr.fresh = true;
  if (dr.phase != Phase::started) return;
  const DriveState s = dr.view.state;
  const bool resetting =
      dr.view.step == EnableStep::wait_status || dr.view.step == EnableStep::fault_reset;
  switch (state_) {
    case MasterState::enabling:
      if (is_fault(s) && !resetting) fail(FaultKind::drive_fault, dr.emcy_since_enable, &dr);
      break;
    case MasterState::operational:
      if (is_fault(s)) {
        fail(FaultKind::drive_fault, dr.emcy_since_enable, &dr);
      } else if (s != DriveState::operation_enabled) {
        fail(FaultKind::drive_left_enabled, pdo.statusword, &dr);
      }
      break;
    case MasterState::quick_stopped:
    case MasterState::disabled:
      if (is_fault(s)) fail(FaultKind::drive_fault, dr.emcy_since_enable, &dr);
      break;
    default:
      break;
  }
}

void Cia402Master::on_position(Drive& dr, const DrivePositionPdo& pdo, std::int64_t stamp_ns) {
  ++stats_.tpdos;
  if (stamp_ns > newest_tpdo_ns_) newest_tpdo_ns_ = stamp_ns;
  dr.view.position_actual = pdo.position_actual;
  if (dr.position_valid) {
    // Modular difference: a 32-bit position counter wraps.
    const auto delta = static_cast<std::int32_t>(static_cast<std::uint32_t>(pdo.position_actual) -
                                                 static_cast<std::uint32_t>(dr.last_position));
    dr.travel_counts += delta;
  }
  dr.last_position = pdo.position_actual;
  dr.position_valid = true;
}

// ---- Timeouts and sequencing ----

void Cia402Master::check_timeouts(std::int64_t now_ns) {
  for (Drive& dr : drives_) {
    if (!dr.hb_monitor || dr.hb_lost) continue;
    if (now_ns - dr.hb_ref_ns <= config_.drive_heartbeat_timeout_ns) continue;
    dr.hb_lost = true;
    dr.view.heartbeat_seen = false;
    ++stats_.heartbeat_losses;
    fail(FaultKind::heartbeat_lost, emcy::kHeartbeat, &dr);
  }
  if (state_ != MasterState::booting && state_ != MasterState::configuring) return;
  for (Drive& dr : drives_) {
    if (dr.phase == Phase::wait_boot && now_ns - bring_up_start_ns_ > config_.boot_timeout_ns) {
      fail(FaultKind::boot_timeout, 0, &dr);
      return;
    }
  }
  for (Drive& dr : drives_) {
    if (dr.phase != Phase::configuring || !dr.sdo_waiting || now_ns < dr.sdo_deadline_ns) continue;
    ++stats_.sdo_timeouts;
    const SdoJob& j = dr.jobs[dr.job];
    send(encode_sdo_abort(dr.cfg.node_id, SdoDirection::to_server, j.index, j.sub,
                          SdoAbortCode::timeout));
    if (dr.attempt < config_.sdo_retries) {
      ++dr.attempt;
      send_sdo(dr, now_ns);
    } else {
      dr.sdo_waiting = false;
      fail(FaultKind::sdo_timeout, static_cast<std::uint32_t>(SdoAbortCode::timeout), &dr);
      return;
    }
  }
}

void Cia402Master::advance_bring_up(std::int64_t now_ns) {
  if (state_ != MasterState::booting && state_ != MasterState::configuring) return;
  bool waiting = false, configured = true;
  for (const Drive& dr : drives_) {
    waiting = waiting || dr.phase == Phase::wait_boot;
    configured = configured && dr.phase == Phase::configured;
  }
  if (!configured) {
    state_ = waiting ? MasterState::booting : MasterState::configuring;
    return;
  }
  for (Drive& dr : drives_) {
    dr.phase = Phase::started;
    dr.nmt_command = NmtCommand::start;
    send_nmt(dr);
  }
  started_ = true;
  next_cycle_ns_ = now_ns;
  begin_enable(now_ns);
}

void Cia402Master::advance_enable(Drive& dr, std::int64_t now_ns) {
  using S = DriveState;
  while (dr.view.step != EnableStep::done) {
    if (now_ns - dr.step_start_ns > config_.step_timeout_ns) {
      fail(FaultKind::enable_timeout, dr.view.statusword, &dr);
      return;
    }
    const EnableStep step = dr.view.step;
    const auto next = static_cast<EnableStep>(static_cast<std::uint8_t>(step) + 1);
    if (step == EnableStep::wait_status) {
      if (!dr.fresh) return;
      set_step(dr, next, now_ns);
      continue;
    }
    const S s = dr.view.state;
    S goal = S::operation_enabled;
    std::uint16_t word = cw::kEnableOperationCmd;
    switch (step) {
      case EnableStep::fault_reset:
        goal = S::switch_on_disabled;
        word = cw::kDisableVoltage;
        break;
      case EnableStep::disable_voltage:
        goal = S::switch_on_disabled;
        word = cw::kDisableVoltage;
        break;
      case EnableStep::shutdown:
        goal = S::ready_to_switch_on;
        word = cw::kShutdown;
        break;
      case EnableStep::switch_on:
        goal = S::switched_on;
        word = cw::kSwitchOnCmd;
        break;
      default:
        break;
    }
    if (!dr.commanded) {
      if (step == EnableStep::fault_reset && s == S::fault_reaction_active) return;  // not yet
      bool skip = s == goal;
      if (step == EnableStep::fault_reset) skip = s != S::fault;
      if (step == EnableStep::disable_voltage)
        skip = s != S::ready_to_switch_on && s != S::switched_on && s != S::operation_enabled &&
               s != S::quick_stop_active;
      if (skip) {
        set_step(dr, next, now_ns);
        continue;
      }
      dr.controlword = word;  // fault reset: bit 7 low first, for the edge
      dr.commanded = true;
      dr.fresh = dr.cycle_since_step = false;
      return;
    }
    if (step == EnableStep::fault_reset && !(dr.controlword & cw::kFaultReset)) {
      if (!dr.cycle_since_step) return;  // the low level has not gone out yet
      dr.controlword = cw::kFaultResetCmd;
      dr.fresh = dr.cycle_since_step = false;
      return;
    }
    if (!dr.fresh || s != goal) return;
    set_step(dr, next, now_ns);
  }
}

}  // namespace nearfar::drivers::can
