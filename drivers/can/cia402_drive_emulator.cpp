#include "drivers/can/cia402_drive_emulator.hpp"

#include <cmath>
#include <stdexcept>

namespace nearfar::drivers::can {

namespace {

constexpr std::int64_t kMsNs = 1'000'000;

bool in_pdo_params(std::uint16_t index) {
  return index >= kObjRpdoComm && index < kObjTpdoMap + DriveEmulator::kPdoCount;
}
bool is_comm(std::uint16_t index, std::uint16_t base) {
  return index >= base && index < base + DriveEmulator::kPdoCount;
}

std::uint32_t mask(std::uint32_t v, std::uint8_t bytes) {
  return bytes >= 4 ? v : v & ((1u << (8 * bytes)) - 1);
}

std::uint8_t register_for(std::uint16_t code) {
  std::uint8_t reg = emcy::kRegGeneric;
  switch (code >> 12) {
    case 0x2:
      reg |= emcy::kRegCurrent;
      break;
    case 0x3:
      reg |= emcy::kRegVoltage;
      break;
    case 0x4:
      reg |= emcy::kRegTemperature;
      break;
    case 0x8:
      reg |= (code >> 8) == 0x81 ? emcy::kRegCommunication : emcy::kRegProfile;
      break;
    case 0xF:
      reg |= emcy::kRegVendor;
      break;
  }
  return reg;
}

}  // namespace

DriveEmulator::DriveEmulator(Transport& bus, const DriveEmulatorConfig& config, std::int64_t now_ns)
    : bus_(bus), config_(config) {
  if (!is_node_id(config.node_id))
    throw std::invalid_argument("DriveEmulatorConfig.node_id must be 1..127");
  if (config.boot_time_ns < 0)
    throw std::invalid_argument("DriveEmulatorConfig.boot_time_ns must be >= 0");
  if (config.reset_time_ns < 0)
    throw std::invalid_argument("DriveEmulatorConfig.reset_time_ns must be >= 0");
  if (config.max_acceleration == 0)
    throw std::invalid_argument("DriveEmulatorConfig.max_acceleration must be > 0");
  build_dictionary();
  last_motion_ns_ = now_ns;
  power_cycle(now_ns);
}

// ---- Dictionary ----

void DriveEmulator::build_dictionary() {
  const std::uint32_t id = config_.node_id;
  auto add = [&](std::uint16_t index, std::uint8_t sub, std::uint8_t bytes, Access access, Map map,
                 bool is_signed, std::uint32_t value) {
    od_default_[od_size_++] = Entry{index, sub, bytes, access, map, is_signed, value};
  };
  const Access ro = Access::ro, rw = Access::rw;
  // The first eight are the slots named in the header.
  add(kObjTargetVelocity, 0, 4, rw, Map::rx, true, 0);
  add(kObjModesOfOperation, 0, 1, rw, Map::rx, true, 0);
  add(kObjProfileAcceleration, 0, 4, rw, Map::rx, false, 1000);
  add(kObjProfileDeceleration, 0, 4, rw, Map::rx, false, 1000);
  add(kObjQuickStopDeceleration, 0, 4, rw, Map::rx, false, 5000);
  add(kObjQuickStopOption, 0, 2, rw, Map::none, true, 2);
  add(kObjProducerHeartbeat, 0, 2, rw, Map::none, false, 0);
  add(kObjConsumerHeartbeat, 1, 4, rw, Map::none, false, 0);
  add(kObjDeviceType, 0, 4, ro, Map::none, false, config_.device_type);
  add(kObjErrorRegister, 0, 1, ro, Map::tx, false, 0);
  add(kObjConsumerHeartbeat, 0, 1, ro, Map::none, false, 1);
  add(kObjIdentity, 0, 1, ro, Map::none, false, 1);
  add(kObjIdentity, 1, 4, ro, Map::none, false, 0x0000'4E46);  // vendor id "NF"
  for (std::uint16_t n = 0; n < kPdoCount; ++n) {
    const std::uint32_t off = 0x100u * n;
    add(kObjRpdoComm + n, 0, 1, ro, Map::none, false, 2);
    add(kObjRpdoComm + n, 1, 4, rw, Map::none, false,
        (n == 0 ? 0 : kPdoCobInvalid) | (kCobRpdo1 + off + id));
    add(kObjRpdoComm + n, 2, 1, rw, Map::none, false, kPdoEventDriven);
    add(kObjTpdoComm + n, 0, 1, ro, Map::none, false, 2);
    add(kObjTpdoComm + n, 1, 4, rw, Map::none, false,
        (n == 0 ? 0 : kPdoCobInvalid) | (kCobTpdo1 + off + id));
    add(kObjTpdoComm + n, 2, 1, rw, Map::none, false, kPdoEventDriven);
    // Predefined: RPDO1 = controlword, TPDO1 = statusword, the rest empty.
    add(kObjRpdoMap + n, 0, 1, rw, Map::none, false, n == 0 ? 1 : 0);
    add(kObjTpdoMap + n, 0, 1, rw, Map::none, false, n == 0 ? 1 : 0);
    for (std::uint8_t s = 1; s <= 8; ++s) {
      const bool first = n == 0 && s == 1;
      add(kObjRpdoMap + n, s, 4, rw, Map::none, false,
          first ? pdo_map_entry(kObjControlword, 0, 16) : 0);
      add(kObjTpdoMap + n, s, 4, rw, Map::none, false,
          first ? pdo_map_entry(kObjStatusword, 0, 16) : 0);
    }
  }
  add(kObjErrorCode, 0, 2, ro, Map::tx, false, 0);
  add(kObjControlword, 0, 2, rw, Map::rx, false, 0);
  add(kObjStatusword, 0, 2, ro, Map::tx, false, 0);
  add(kObjModesDisplay, 0, 1, ro, Map::tx, true, 0);
  add(kObjPositionActual, 0, 4, ro, Map::tx, true, 0);
  add(kObjVelocityActual, 0, 4, ro, Map::tx, true, 0);
  add(kObjSupportedModes, 0, 4, ro, Map::none, false, 1u << 2);  // profile velocity only
  reset_dictionary(false);
}

void DriveEmulator::reset_dictionary(bool communication_only) {
  for (std::size_t i = 0; i < od_size_; ++i) {
    const bool comm = od_default_[i].index < 0x2000;
    if (!communication_only || comm) od_[i] = od_default_[i];
  }
}

DriveEmulator::Entry* DriveEmulator::find(std::uint16_t index, std::uint8_t sub) noexcept {
  for (std::size_t i = 0; i < od_size_; ++i)
    if (od_[i].index == index && od_[i].sub == sub) return &od_[i];
  return nullptr;
}

const DriveEmulator::Entry* DriveEmulator::find(std::uint16_t index,
                                                std::uint8_t sub) const noexcept {
  return const_cast<DriveEmulator*>(this)->find(index, sub);
}

std::uint32_t DriveEmulator::get(std::uint16_t index, std::uint8_t sub) const noexcept {
  const Entry* e = find(index, sub);
  return e ? live_value(*e) : 0;
}

std::uint32_t DriveEmulator::live_value(const Entry& e) const noexcept {
  switch (e.index) {
    case kObjErrorRegister:
      return is_fault(state_) ? register_for(error_code_) : 0;
    case kObjErrorCode:
      return error_code_;
    case kObjControlword:
      return controlword_;
    case kObjStatusword:
      return statusword();
    case kObjModesDisplay:
      return get(kMode);
    case kObjPositionActual:
      return static_cast<std::uint32_t>(position_actual());
    case kObjVelocityActual:
      return static_cast<std::uint32_t>(velocity_actual());
  }
  return e.value;
}

bool DriveEmulator::read_object(std::uint16_t index, std::uint8_t sub,
                                std::uint32_t& value) const noexcept {
  const Entry* e = find(index, sub);
  if (!e) return false;
  value = live_value(*e);
  return true;
}

// ---- State ----

std::int32_t DriveEmulator::velocity_actual() const noexcept {
  return static_cast<std::int32_t>(std::lround(velocity_));
}

std::int32_t DriveEmulator::position_actual() const noexcept {
  // Wraps like a 32-bit position counter.
  return static_cast<std::int32_t>(static_cast<std::uint32_t>(std::llround(position_)));
}

std::uint16_t DriveEmulator::statusword() const noexcept {
  std::uint16_t w = state_bits(state_) | sw::kRemote;
  switch (state_) {
    case DriveState::ready_to_switch_on:
    case DriveState::switched_on:
    case DriveState::operation_enabled:
    case DriveState::quick_stop_active:
    case DriveState::fault_reaction_active:
      w |= sw::kVoltageEnabled;
      break;
    default:
      break;
  }
  const double target =
      state_ == DriveState::operation_enabled ? static_cast<std::int32_t>(get(kTarget)) : 0.0;
  const bool moving_state =
      state_ == DriveState::operation_enabled || state_ == DriveState::quick_stop_active;
  if (moving_state && std::fabs(velocity_ - target) < 0.5) w |= sw::kTargetReached;
  return w;
}

// ---- Faults ----

void DriveEmulator::inject_fault(std::uint16_t emcy_code) {
  injected_cause_ = true;
  injected_code_ = emcy_code;
  inject_pending_ = true;
}

void DriveEmulator::power_cycle(std::int64_t now_ns) {
  power_ = Power::booting;
  pending_reset_ = Reset::power_on;
  boot_at_ns_ = now_ns + config_.boot_time_ns;
  nmt_ = NmtState::boot_up;
  state_ = DriveState::not_ready_to_switch_on;
  velocity_ = position_ = 0;
  controlword_ = error_code_ = 0;
  injected_cause_ = consumer_cause_ = inject_pending_ = false;
  emcy_count_ = 0;
}

// ---- Step ----

void DriveEmulator::step(std::int64_t now_ns) {
  now_ns_ = now_ns;
  update_motion(now_ns);
  Frame f;
  if (power_ == Power::booting) {
    while (bus_.receive(f)) ++stats_.dropped_rx;
    if (now_ns < boot_at_ns_) return;
    boot();
  }
  if (inject_pending_) {
    inject_pending_ = false;
    enter_fault(injected_code_, register_for(injected_code_));
  }
  while (bus_.receive(f)) {
    if (silent_) {
      ++stats_.dropped_rx;
      continue;
    }
    handle(f);
  }
  if (silent_) {
    emcy_count_ = 0;  // a dead controller sends nothing later either
    return;
  }
  check_consumer();
  send_event_tpdos();
  send_heartbeat_if_due();
  flush_emcy();
}

void DriveEmulator::boot() {
  const Reset kind = pending_reset_;
  power_ = Power::on;
  reset_dictionary(kind == Reset::communication);
  if (kind != Reset::communication) {
    state_ = DriveState::switch_on_disabled;  // transitions 0 and 1 happen on their own
    controlword_ = error_code_ = 0;
    position_ = 0;
    if (injected_cause_) inject_pending_ = true;  // a hardware cause survives a reset node
  }
  consumer_cause_ = false;  // monitoring restarts with the new configuration
  consumer_armed_ = false;
  rpdo_has_pending_ = {};
  tpdo_sync_count_ = {};
  tpdo_sent_once_ = {};
  nmt_ = NmtState::pre_operational;
  send(encode_heartbeat(config_.node_id, NmtState::boot_up));
}

void DriveEmulator::handle(const Frame& f) {
  if (f.error || f.rtr || f.extended) return;
  const std::uint8_t id = config_.node_id;
  if (f.id == kCobNmt) {
    const auto d = decode_nmt(f);
    if (d.ok() && (d.value.node_id == 0 || d.value.node_id == id)) handle_nmt(d.value);
    return;
  }
  const std::uint32_t consumer = get(kConsumerHb);
  const std::uint32_t watched = (consumer >> 16) & 0xFF;
  if (is_node_id(watched) && f.id == kCobHeartbeat + watched) {
    if (decode_heartbeat(f).ok()) {
      consumer_last_ns_ = now_ns_;
      consumer_armed_ = true;
      consumer_cause_ = false;
    }
    return;
  }
  const bool sdo_ok = nmt_ == NmtState::pre_operational || nmt_ == NmtState::operational;
  if (f.id == kCobSdoRequest + id && sdo_ok) {
    const auto d = decode_sdo_request(f);
    if (d.ok()) {
      handle_sdo(d.value);
    } else if (d.error == CodecError::unknown_sdo_command ||
               d.error == CodecError::sdo_not_expedited) {
      ++stats_.sdo_aborts;
      send(encode_sdo_abort(id, SdoDirection::to_client, d.value.index, d.value.subindex,
                            SdoAbortCode::bad_command));
    }
    return;
  }
  if (nmt_ != NmtState::operational) return;
  if (f.id == kCobSync) {
    if (decode_sync(f).ok()) handle_sync();
    return;
  }
  for (std::size_t n = 0; n < kPdoCount; ++n) {
    const std::uint32_t cob = get(static_cast<std::uint16_t>(kObjRpdoComm + n), 1);
    if ((cob & kPdoCobInvalid) || (cob & 0x7FF) != f.id) continue;
    const std::uint8_t type =
        static_cast<std::uint8_t>(get(static_cast<std::uint16_t>(kObjRpdoComm + n), 2));
    if (type <= 240) {
      rpdo_pending_[n] = f;
      rpdo_has_pending_[n] = true;
    } else {
      apply_rpdo(n, f);
    }
  }
}

void DriveEmulator::handle_nmt(const NmtMessage& m) {
  ++stats_.nmt_commands;
  switch (m.command) {
    case NmtCommand::start:
      set_nmt(NmtState::operational);
      break;
    case NmtCommand::stop:
      set_nmt(NmtState::stopped);
      break;
    case NmtCommand::enter_pre_operational:
      set_nmt(NmtState::pre_operational);
      break;
    case NmtCommand::reset_node:
    case NmtCommand::reset_communication:
      set_nmt(NmtState::boot_up);
      power_ = Power::booting;
      pending_reset_ = m.command == NmtCommand::reset_node ? Reset::node : Reset::communication;
      boot_at_ns_ = now_ns_ + config_.reset_time_ns;
      break;
  }
}

void DriveEmulator::set_nmt(NmtState s) {
  if (nmt_ == NmtState::operational && s != NmtState::operational &&
      state_ == DriveState::operation_enabled)
    state_ = DriveState::quick_stop_active;  // 0x6007 = 3: abort connection -> quick stop
  if (s == NmtState::operational && nmt_ != NmtState::operational) {
    tpdo_sync_count_ = {};
    tpdo_sent_once_ = {};
  }
  nmt_ = s;
}

// ---- Timers ----

void DriveEmulator::check_consumer() {
  const std::uint32_t entry = get(kConsumerHb);
  const std::uint32_t node = (entry >> 16) & 0xFF, ms = entry & 0xFFFF;
  if (!is_node_id(node) || ms == 0 || !consumer_armed_) return;
  if (now_ns_ - consumer_last_ns_ <= std::int64_t{ms} * kMsNs) return;
  consumer_armed_ = false;  // re-armed by the next heartbeat
  consumer_cause_ = true;
  ++stats_.consumer_timeouts;
  enter_fault(emcy::kHeartbeat, emcy::kRegGeneric | emcy::kRegCommunication);
  if (nmt_ == NmtState::operational) set_nmt(NmtState::pre_operational);
}

void DriveEmulator::send_heartbeat_if_due() {
  const std::int64_t period = std::int64_t{get(kProducerHb)} * kMsNs;
  if (period == 0 || now_ns_ < next_heartbeat_ns_) return;
  ++stats_.heartbeats;
  send(encode_heartbeat(config_.node_id, nmt_));
  next_heartbeat_ns_ += period;
  if (next_heartbeat_ns_ <= now_ns_) next_heartbeat_ns_ = now_ns_ + period;
}

void DriveEmulator::queue_emcy(std::uint16_t code, std::uint8_t reg) {
  if (emcy_count_ == emcy_queue_.size()) return;
  Emcy& e = emcy_queue_[emcy_count_++];
  e = Emcy{};
  e.node_id = config_.node_id;
  e.code = code;
  e.error_register = reg;
}

void DriveEmulator::flush_emcy() {
  const bool allowed = nmt_ == NmtState::pre_operational || nmt_ == NmtState::operational;
  for (std::size_t i = 0; allowed && i < emcy_count_; ++i) {
    ++stats_.emcys;
    send(encode_emcy(emcy_queue_[i]));
  }
  emcy_count_ = 0;
}

void DriveEmulator::send(const Frame& frame) {
  if (silent_) return;
  if (bus_.send(frame) != SendResult::sent) ++stats_.tx_failed;
}

// ---- SDO server ----

void DriveEmulator::handle_sdo(const SdoMessage& m) {
  ++stats_.sdo_requests;
  if (now_ns_ < sdo_stall_until_ns_) {
    ++stats_.dropped_rx;
    return;
  }
  if (m.command == SdoCommand::abort) return;
  const std::uint8_t id = config_.node_id;
  Entry* e = find(m.index, m.subindex);
  SdoAbortCode code = SdoAbortCode::none;
  if (!e) {
    code = find(m.index, 0) ? SdoAbortCode::no_subindex : SdoAbortCode::no_object;
  } else if (m.command == SdoCommand::download) {
    code = check_write(*e, m.value, m.size);
  }
  if (code != SdoAbortCode::none) {
    ++stats_.sdo_aborts;
    send(encode_sdo_abort(id, SdoDirection::to_client, m.index, m.subindex, code));
    return;
  }
  if (m.command == SdoCommand::upload) {
    send(encode_sdo_upload_response(id, m.index, m.subindex, mask(live_value(*e), e->bytes),
                                    e->bytes));
    return;
  }
  write_object(*e, mask(m.value, e->bytes));
  send(encode_sdo_download_response(id, m.index, m.subindex));
}

SdoAbortCode DriveEmulator::check_write(const Entry& e, std::uint32_t raw,
                                        std::uint8_t size) const noexcept {
  if (e.access == Access::ro) return SdoAbortCode::read_only;
  if (size != 0 && size > e.bytes) return SdoAbortCode::length_too_long;
  if (size != 0 && size < e.bytes) return SdoAbortCode::length_too_short;
  const std::uint32_t v = mask(raw, e.bytes);
  if (in_pdo_params(e.index)) {
    // CiA 301: PDO parameters are changed in pre-operational only.
    if (nmt_ != NmtState::pre_operational) return SdoAbortCode::device_state;
    const bool rx = e.index < kObjTpdoComm;
    const std::uint16_t n = static_cast<std::uint16_t>(e.index & 0x3);
    const std::uint16_t comm = static_cast<std::uint16_t>((rx ? kObjRpdoComm : kObjTpdoComm) + n);
    const std::uint32_t cob = get(comm, 1);
    const bool valid = (cob & kPdoCobInvalid) == 0;
    if (is_comm(e.index, kObjRpdoComm) || is_comm(e.index, kObjTpdoComm)) {
      if (e.sub == 1) {
        if (v & (1u << 29)) return SdoAbortCode::value_range;  // no 29-bit identifiers
        if (valid && (v & kPdoCobInvalid) == 0 && v != cob) return SdoAbortCode::value_range;
      }
      if (e.sub == 2 && v > 240 && v < 252) return SdoAbortCode::value_range;
      return SdoAbortCode::none;
    }
    // Mapping: only while the PDO is invalid; entries only while sub 0 is 0.
    if (valid) return SdoAbortCode::device_state;
    const Map dir = rx ? Map::rx : Map::tx;
    auto entry_ok = [&](std::uint32_t entry) {
      const PdoMapEntry me = decode_pdo_map_entry(entry);
      const Entry* obj = find(me.index, me.subindex);
      if (!obj) return SdoAbortCode::no_object;
      if (obj->map != dir || me.bits != obj->bytes * 8) return SdoAbortCode::not_mappable;
      return SdoAbortCode::none;
    };
    if (e.sub == 0) {
      if (v > 8) return SdoAbortCode::value_range;
      unsigned bits = 0;
      for (std::uint8_t s = 1; s <= v; ++s) {
        const std::uint32_t entry = get(e.index, s);
        if (const SdoAbortCode c = entry_ok(entry); c != SdoAbortCode::none)
          return SdoAbortCode::not_mappable;
        bits += entry & 0xFF;
      }
      return bits > 64 ? SdoAbortCode::pdo_too_long : SdoAbortCode::none;
    }
    if (get(e.index, 0) != 0) return SdoAbortCode::device_state;
    return v == 0 ? SdoAbortCode::none : entry_ok(v);
  }
  switch (e.index) {
    case kObjModesOfOperation:
      if (v != 0 && v != static_cast<std::uint32_t>(OperationMode::profile_velocity))
        return SdoAbortCode::value_range;
      break;
    case kObjQuickStopOption:
      if (v != 1 && v != 2 && v != 5 && v != 6) return SdoAbortCode::value_range;
      break;
    case kObjProfileAcceleration:
    case kObjProfileDeceleration:
    case kObjQuickStopDeceleration:
      if (v == 0) return SdoAbortCode::value_too_low;
      if (v > config_.max_acceleration) return SdoAbortCode::value_too_high;
      break;
  }
  return SdoAbortCode::none;
}

void DriveEmulator::write_object(Entry& e, std::uint32_t value) {
  if (e.index == kObjControlword) {
    on_controlword(static_cast<std::uint16_t>(value));
    return;
  }
  e.value = value;
  if (e.index == kObjProducerHeartbeat) next_heartbeat_ns_ = now_ns_ + std::int64_t{value} * kMsNs;
  if (e.index == kObjConsumerHeartbeat) consumer_armed_ = false;
}

// ---- PDOs ----

void DriveEmulator::handle_sync() {
  ++stats_.syncs;
  for (std::size_t n = 0; n < kPdoCount; ++n) {
    if (!rpdo_has_pending_[n]) continue;
    rpdo_has_pending_[n] = false;
    apply_rpdo(n, rpdo_pending_[n]);
  }
  for (std::size_t n = 0; n < kPdoCount; ++n) {
    const auto comm = static_cast<std::uint16_t>(kObjTpdoComm + n);
    const std::uint32_t type = get(comm, 2);
    if (type > 240) continue;
    const std::uint32_t every = type == 0 ? 1 : type;
    if (++tpdo_sync_count_[n] % every != 0) continue;
    Frame f;
    if (!pack_tpdo(n, f)) continue;
    ++stats_.tpdos;
    send(f);
  }
}

void DriveEmulator::apply_rpdo(std::size_t n, const Frame& f) {
  const auto map = static_cast<std::uint16_t>(kObjRpdoMap + n);
  const std::uint32_t count = get(map, 0);
  std::size_t bytes = 0;
  for (std::uint8_t s = 1; s <= count; ++s) bytes += (get(map, s) & 0xFF) / 8;
  if (f.len < bytes) {
    ++stats_.pdo_length_errors;
    queue_emcy(emcy::kPdoLength, emcy::kRegGeneric | emcy::kRegCommunication);
    return;
  }
  ++stats_.rpdos;
  std::size_t offset = 0;
  for (std::uint8_t s = 1; s <= count; ++s) {
    const PdoMapEntry me = decode_pdo_map_entry(get(map, s));
    const std::size_t size = me.bits / 8u;
    std::uint32_t v = 0;
    Entry* obj = find(me.index, me.subindex);
    if (obj && unpack_le(f, offset, size, v)) {
      // Values out of range are ignored, as a drive ignores a bad PDO field.
      if (obj->index == kObjControlword || check_write(*obj, v, 0) == SdoAbortCode::none)
        write_object(*obj, v);
    }
    offset += size;
  }
}

bool DriveEmulator::pack_tpdo(std::size_t n, Frame& out) const noexcept {
  const std::uint32_t cob = get(static_cast<std::uint16_t>(kObjTpdoComm + n), 1);
  if (cob & kPdoCobInvalid) return false;
  const auto map = static_cast<std::uint16_t>(kObjTpdoMap + n);
  const std::uint32_t count = get(map, 0);
  if (count == 0) return false;
  out = Frame{};
  out.id = cob & 0x7FF;
  std::size_t offset = 0;
  for (std::uint8_t s = 1; s <= count; ++s) {
    const PdoMapEntry me = decode_pdo_map_entry(get(map, s));
    const Entry* obj = find(me.index, me.subindex);
    const std::size_t size = me.bits / 8u;
    if (!obj || !pack_le(out, offset, live_value(*obj), size)) return false;
    offset += size;
  }
  return true;
}

void DriveEmulator::send_event_tpdos() {
  if (nmt_ != NmtState::operational) return;
  for (std::size_t n = 0; n < kPdoCount; ++n) {
    if (get(static_cast<std::uint16_t>(kObjTpdoComm + n), 2) < 254) continue;
    Frame f;
    if (!pack_tpdo(n, f)) continue;
    if (tpdo_sent_once_[n] && f == tpdo_last_[n]) continue;
    tpdo_sent_once_[n] = true;
    tpdo_last_[n] = f;
    ++stats_.tpdos;
    send(f);
  }
}

// ---- Power state machine ----

bool DriveEmulator::transition(int number, DriveState to) noexcept {
  if (number == refused_transition_) return false;
  state_ = to;
  return true;
}

void DriveEmulator::on_controlword(std::uint16_t word) {
  const bool edge = (word & cw::kFaultReset) && !(controlword_ & cw::kFaultReset);
  controlword_ = word;
  using S = DriveState;
  using C = ControlCommand;
  if (state_ == S::fault) {
    if (edge && !fault_cause_active() && transition(15, S::switch_on_disabled)) {
      error_code_ = 0;
      queue_emcy(emcy::kErrorReset, 0);
    }
    return;
  }
  const C c = decode_controlword(word);
  const bool off = c == C::disable_voltage || c == C::quick_stop;
  switch (state_) {
    case S::switch_on_disabled:
      if (c == C::shutdown) transition(2, S::ready_to_switch_on);
      break;
    case S::ready_to_switch_on:
      if (c == C::switch_on) transition(3, S::switched_on);
      if (c == C::enable_operation && transition(3, S::switched_on))
        transition(4, S::operation_enabled);
      if (off) transition(7, S::switch_on_disabled);
      break;
    case S::switched_on:
      if (c == C::enable_operation) transition(4, S::operation_enabled);
      if (c == C::shutdown) transition(6, S::ready_to_switch_on);
      if (off) transition(10, S::switch_on_disabled);
      break;
    case S::operation_enabled:
      if (c == C::switch_on) transition(5, S::switched_on);
      if (c == C::shutdown) transition(8, S::ready_to_switch_on);
      if (c == C::disable_voltage) transition(9, S::switch_on_disabled);
      if (c == C::quick_stop) transition(11, S::quick_stop_active);
      break;
    case S::quick_stop_active:
      if (c == C::disable_voltage) transition(12, S::switch_on_disabled);
      if (c == C::enable_operation && get(kQsOption) >= 5) transition(16, S::operation_enabled);
      break;
    default:
      break;  // not ready, fault reaction: commands wait
  }
}

void DriveEmulator::enter_fault(std::uint16_t code, std::uint8_t reg) {
  error_code_ = code;
  queue_emcy(code, reg | emcy::kRegGeneric);
  if (state_ != DriveState::fault) state_ = DriveState::fault_reaction_active;  // 13
}

// ---- Motion ----

void DriveEmulator::update_motion(std::int64_t now_ns) {
  const double dt = static_cast<double>(now_ns - last_motion_ns_) * 1e-9;
  last_motion_ns_ = now_ns;
  if (dt <= 0) return;
  using S = DriveState;
  const std::uint32_t option = get(kQsOption);
  const double accel = get(kAccel), decel = get(kDecel), qs = get(kQsDecel);
  double target = 0, slow_rate = qs;
  if (state_ == S::operation_enabled) {
    const bool pv = get(kMode) == static_cast<std::uint32_t>(OperationMode::profile_velocity);
    if (pv && !(controlword_ & cw::kHalt)) target = static_cast<std::int32_t>(get(kTarget));
    slow_rate = decel;
  } else if (state_ == S::quick_stop_active && (option == 1 || option == 5)) {
    slow_rate = decel;
  }
  const double v0 = velocity_;
  const bool speeding_up =
      std::fabs(target) > std::fabs(v0) && (v0 == 0 || (target > 0) == (v0 > 0));
  const double rate = speeding_up ? accel : slow_rate;
  // A reversal slows to 0 first, then speeds up (next step).
  const double goal = (v0 != 0 && target != 0 && (target > 0) != (v0 > 0)) ? 0.0 : target;
  const double dv = goal - v0, max_dv = rate * dt;
  velocity_ = std::fabs(dv) <= max_dv ? goal : v0 + std::copysign(max_dv, dv);
  position_ += 0.5 * (v0 + velocity_) * dt;
  if (velocity_ == 0 && state_ == S::fault_reaction_active) state_ = S::fault;  // 14
  if (velocity_ == 0 && state_ == S::quick_stop_active && option <= 2)
    state_ = S::switch_on_disabled;  // 12, automatic once stopped
}

}  // namespace nearfar::drivers::can
