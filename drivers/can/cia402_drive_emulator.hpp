#pragma once
// A CiA 402 wheel drive on a Transport, behaving as the master expects a real one to, so that
// Cia402Master runs unchanged against it in host tests and in the simulator (the ArduPilot
// SITL pattern: the simulated device speaks the real wire protocol).
//
// What it implements (CiA 301 / CiA 402):
// - NMT: boot-up heartbeat after boot_time_ns (power-on) or reset_time_ns (reset node /
//   communication); pre-operational, operational, stopped. SDO is served in pre-operational
//   and operational, PDOs only in operational. Reset communication resets 0x1000..0x1FFF,
//   reset node everything (like a power cycle, but after reset_time_ns).
// - Expedited SDO on a fixed dictionary: 0x1000, 0x1001, 0x1016:1, 0x1017, 0x1018:1,
//   RPDO/TPDO 1..4 communication (sub 1 COB-ID, sub 2 type) and mapping (8 entries), 0x603F,
//   0x6040, 0x6041, 0x605A, 0x6060 (0 or 3), 0x6061, 0x6064, 0x606C, 0x6083..0x6085, 0x60FF,
//   0x6502. Aborts: 0x06020000 unknown object, 0x06090011 unknown sub-index, 0x06010002
//   read-only, 0x06070012/13 wrong size, 0x06090030/31/32 bad values, 0x06040041/42 bad
//   mapping, 0x08000022 for PDO parameters written outside pre-operational or mapping entries
//   written while the PDO is valid or sub 0 is not 0 (CiA 301 remap sequence), 0x05040001 for
//   segmented/block transfers.
// - Heartbeat producer per 0x1017; consumer per 0x1016:1, armed by the first heartbeat of the
//   watched node: a gap beyond the time gives EMCY 0x8130, the fault reaction, and NMT
//   pre-operational (the CiA 301 default 0x1029 behaviour). The cause clears when heartbeats
//   resume or on a reset; the fault stays until a fault reset.
// - PDOs as mapped: RPDO type 0..240 acts at the next SYNC, 254/255 at once; TPDO type
//   1..240 on every n-th SYNC (0 like 1), 254/255 whenever the mapped values change. An RPDO
//   shorter than its mapping is dropped with EMCY 0x8210.
// - The power state machine by the CiA 402 transition table (2..16; "switch on + enable
//   operation" from ready to switch on does 3 then 4), fault reset on the rising edge of
//   controlword bit 7, accepted only when no fault cause is active.
// - Profile velocity (0x6060 = 3): in operation enabled velocity actual follows 0x60FF at
//   0x6083 when speeding up and 0x6084 when slowing or reversing (halt bit 8: to 0 at 0x6084);
//   position integrates velocity (trapezoid per step). Units are the drive's: counts/s,
//   counts/s^2, counts.
//
// Choices where the paper is silent (documented so that tests can rely on them):
// - Quick stop follows 0x605A (1/5: 0x6084 ramp, 2/6: 0x6085 ramp; 1/2 then switch on
//   disabled, 5/6 stay in quick stop active); the default is 2, the CiA 402 default.
// - Fault reaction: decelerate on the 0x6085 ramp, then fault (power stage off). Any state
//   without an enabled power stage coasts down at the 0x6085 rate (friction), so that a wheel
//   never keeps turning without torque.
// - Leaving NMT operational while operation is enabled quick-stops (0x6007 = 3, "abort
//   connection: quick stop").
// - go_silent: a dead CAN controller: nothing is sent and received frames are discarded, but
//   the power stage keeps doing what it did (the classic accident the master must cover).
// - power_cycle: the wheel stops at once, position restarts at 0, the dictionary and any
//   injected fault cause are forgotten.
//
// step() handles the frames received since the last step and emits what is due. No heap
// allocation after construction.
#include <array>
#include <cstddef>
#include <cstdint>

#include "drivers/can/can_transport.hpp"
#include "drivers/can/canopen_codec.hpp"
#include "drivers/can/cia402.hpp"

namespace nearfar::drivers::can {

struct DriveEmulatorConfig {
  std::uint8_t node_id = 1;
  std::int64_t boot_time_ns = 200'000'000;       // power-on to boot-up heartbeat
  std::int64_t reset_time_ns = 5'000'000;        // NMT reset node / communication to boot-up
  std::uint32_t device_type = 0x00020192;        // CiA 402 servo drive
  std::uint32_t max_acceleration = 100'000'000;  // 0x6083..0x6085 above: abort 0x06090031
};

struct DriveEmulatorStats {
  std::uint64_t sdo_requests = 0, sdo_aborts = 0, syncs = 0, rpdos = 0, tpdos = 0;
  std::uint64_t heartbeats = 0, emcys = 0, nmt_commands = 0;
  std::uint64_t tx_failed = 0;   // sends that returned queue_full or bus_down
  std::uint64_t dropped_rx = 0;  // frames discarded while silent, off, stalled or booting
  std::uint64_t pdo_length_errors = 0;
  std::uint64_t consumer_timeouts = 0;
};

class DriveEmulator {
 public:
  static constexpr std::size_t kPdoCount = 4;  // RPDO 1..4, TPDO 1..4

  // Powered on at now_ns (boot-up heartbeat at now_ns + boot_time_ns). The transport must
  // outlive the emulator. Throws std::invalid_argument naming the field for a node id outside
  // 1..127, negative times or max_acceleration 0.
  DriveEmulator(Transport& bus, const DriveEmulatorConfig& config, std::int64_t now_ns = 0);

  // No heap allocation.
  void step(std::int64_t now_ns);

  // ---- Faults for tests ----
  // EMCY `emcy_code` and the fault reaction (at the next step); the cause stays until
  // clear_fault_cause(), and only then does a fault reset clear the fault.
  void inject_fault(std::uint16_t emcy_code);
  void clear_fault_cause() { injected_cause_ = false; }
  void go_silent(bool silent) { silent_ = silent; }
  // Off at now_ns, boots again boot_time_ns later with a fresh dictionary.
  void power_cycle(std::int64_t now_ns);
  // SDO requests received before until_ns are dropped unanswered.
  void stall_sdo_until(std::int64_t until_ns) { sdo_stall_until_ns_ = until_ns; }
  // The command that would make CiA 402 transition `number` (2..16) is ignored; 0 = none.
  void refuse_transition(int number) { refused_transition_ = number; }

  // ---- State ----
  std::int32_t velocity_actual() const noexcept;  // counts/s
  std::int32_t position_actual() const noexcept;  // counts
  std::int32_t target_velocity() const noexcept { return static_cast<std::int32_t>(get(kTarget)); }
  std::uint16_t controlword() const noexcept { return controlword_; }
  std::uint16_t statusword() const noexcept;
  DriveState state() const noexcept { return state_; }
  NmtState nmt_state() const noexcept { return nmt_; }
  bool booted() const noexcept { return power_ == Power::on; }
  bool fault_cause_active() const noexcept { return injected_cause_ || consumer_cause_; }
  std::uint16_t error_code() const noexcept { return error_code_; }  // 0x603F
  // The dictionary value as an SDO upload would return it; false if the object does not exist.
  bool read_object(std::uint16_t index, std::uint8_t sub, std::uint32_t& value) const noexcept;
  const DriveEmulatorConfig& config() const noexcept { return config_; }
  const DriveEmulatorStats& stats() const noexcept { return stats_; }

 private:
  enum class Access : std::uint8_t { ro, rw };
  enum class Map : std::uint8_t { none, rx, tx };
  struct Entry {
    std::uint16_t index = 0;
    std::uint8_t sub = 0;
    std::uint8_t bytes = 0;
    Access access = Access::ro;
    Map map = Map::none;
    bool is_signed = false;
    std::uint32_t value = 0;
  };
  enum class Power : std::uint8_t { booting, on };
  enum class Reset : std::uint8_t { power_on, node, communication };
  static constexpr std::size_t kMaxEntries = 128, kMaxEmcy = 8;
  // Slots of the frequently used entries (fixed by the table's construction order).
  static constexpr std::size_t kTarget = 0, kMode = 1, kAccel = 2, kDecel = 3, kQsDecel = 4,
                               kQsOption = 5, kProducerHb = 6, kConsumerHb = 7;

  void build_dictionary();
  void reset_dictionary(bool communication_only);
  Entry* find(std::uint16_t index, std::uint8_t sub) noexcept;
  const Entry* find(std::uint16_t index, std::uint8_t sub) const noexcept;
  std::uint32_t get(std::size_t slot) const noexcept { return od_[slot].value; }
  std::uint32_t get(std::uint16_t index, std::uint8_t sub) const noexcept;
  std::uint32_t live_value(const Entry& e) const noexcept;

  void boot();
  void handle(const Frame& frame);
  void handle_nmt(const NmtMessage& m);
  void handle_sdo(const SdoMessage& m);
  SdoAbortCode check_write(const Entry& e, std::uint32_t value, std::uint8_t size) const noexcept;
  void write_object(Entry& e, std::uint32_t value);  // checked already
  void handle_sync();
  void apply_rpdo(std::size_t n, const Frame& frame);
  bool pack_tpdo(std::size_t n, Frame& out) const noexcept;
  void send_event_tpdos();
  void check_consumer();
  void send_heartbeat_if_due();
  void flush_emcy();

  void on_controlword(std::uint16_t word);
  bool transition(int number, DriveState to) noexcept;  // false if refused
  void enter_fault(std::uint16_t code, std::uint8_t reg);
  void queue_emcy(std::uint16_t code, std::uint8_t reg);
  void set_nmt(NmtState s);
  void update_motion(std::int64_t now_ns);
  void send(const Frame& frame);

  Transport& bus_;
  DriveEmulatorConfig config_;
  std::array<Entry, kMaxEntries> od_{};
  std::array<Entry, kMaxEntries> od_default_{};
  std::size_t od_size_ = 0;

  std::int64_t now_ns_ = 0, last_motion_ns_ = 0;
  Power power_ = Power::booting;
  Reset pending_reset_ = Reset::power_on;
  std::int64_t boot_at_ns_ = 0;
  NmtState nmt_ = NmtState::boot_up;  // boot_up = initialising
  DriveState state_ = DriveState::not_ready_to_switch_on;
  std::uint16_t controlword_ = 0, error_code_ = 0;
  double velocity_ = 0, position_ = 0;  // counts/s, counts

  bool injected_cause_ = false, consumer_cause_ = false;
  std::uint16_t injected_code_ = 0;
  bool inject_pending_ = false;
  bool silent_ = false;
  std::int64_t sdo_stall_until_ns_ = 0;
  int refused_transition_ = 0;

  std::int64_t next_heartbeat_ns_ = 0;
  bool consumer_armed_ = false;
  std::int64_t consumer_last_ns_ = 0;

  std::array<Frame, kPdoCount> rpdo_pending_{};
  std::array<bool, kPdoCount> rpdo_has_pending_{};
  std::array<std::uint32_t, kPdoCount> tpdo_sync_count_{};
  std::array<Frame, kPdoCount> tpdo_last_{};
  std::array<bool, kPdoCount> tpdo_sent_once_{};

  std::array<Emcy, kMaxEmcy> emcy_queue_{};
  std::size_t emcy_count_ = 0;
  DriveEmulatorStats stats_;
};

}  // namespace nearfar::drivers::can
