#pragma once
// CANopen master for the robot's two CiA 402 wheel drives (left, right) in profile velocity
// mode, over a Transport (SocketCAN on the robot, InprocBus in tests and the simulator). Time
// is injected: nothing reads a clock; every call that acts takes now_ns.
//
// Bring-up (start): per drive NMT reset communication, wait for its boot-up heartbeat, then in
// pre-operational, by expedited SDO: read 0x1000 (must be a CiA 402 device), 0x1017 producer
// time, 0x1016:1 consumer entry on the master's node id, 0x6060 = 3, 0x6083/0x6084/0x6085,
// then the CiA 301 remap sequence (invalidate COB-ID, type, sub 0 = 0, entries, sub 0 = N,
// validate) for RPDO1 = 0x6040 + 0x60FF (type 255: acts on arrival, so that a quick stop
// does not wait for the next SYNC), TPDO1 = 0x6041 + 0x606C and TPDO2 = 0x6064 (type 1: on
// every SYNC), and RPDO2..4 / TPDO3..4 invalidated. Both drives done: NMT start, then the
// power state machine step by step (fault reset if a drive is in fault - a stale fault left
// from before start - , disable voltage if it is enabled, shutdown, switch on, enable
// operation), each step with its own timeout. Once operational every cycle sends RPDO1 to
// both drives, then SYNC; the drives answer TPDO1 and TPDO2.
//
// Supervision: the master's heartbeat goes out in every state, so that the drives' consumers
// (0x1016) stop them if this firmware dies. A drive silent beyond drive_heartbeat_timeout_ns,
// an EMCY (any code but 0x0000 error reset and the CAN warnings 0x8110 overrun, 0x8120 error
// passive, 0x8140 recovered from bus-off, which a drive sends after bus trouble and which say
// nothing about its power stage: those are recorded and counted), a statusword showing fault, a
// drive leaving operation enabled or NMT operational, or an unexpected boot-up all quick-stop BOTH
// drives at once (not at the next cycle) and latch state fault with a code and a detail naming the
// node. The first fault wins; later ones are counted only. Bus-off (an error frame with kErrBusOff,
// or a send that reports bus_down) is fault "bus-off"; kErrRestarted or any received frame ends it
// and the full bring-up runs again by itself (a fault latched before the bus-off stays latched;
// reset_fault() then runs the bring-up). Controller overflow flags (kErrCrtl) and queue_full
// sends are counted, never fatal: a dropped RPDO or SYNC is repeated next cycle, a dropped SDO
// request retried on timeout, a dropped NMT command resent next step.
//
// Defaults (MasterConfig): drive heartbeat 20 ms, watched with a 60 ms timeout: a dead drive
// is detected <= 60 ms + one step after its last heartbeat and the other one is sent quick stop
// in the same step, well inside 100 ms. The master beats every 20 ms and configures a 60 ms
// consumer time in the drives, so a drive stops itself <= 60 ms after the master's last beat.
// Cycle 10 ms (100 Hz velocity loop), SDO timeout 50 ms with 2 retries, boot-up wait 3 s
// (a drive's power-on boot after an e-stop cut), 500 ms per state-machine step.
// Units: the drives are assumed to use their default factor group, velocity in counts/s and
// acceleration in counts/s^2; counts_per_m converts both from metres.
//
// Not thread-safe: call everything from the one thread that steps it. After construction,
// step(), command(), quick_stop(), disable(), enable() and reset_fault() do not allocate.
#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "drivers/can/can_transport.hpp"
#include "drivers/can/canopen_codec.hpp"
#include "drivers/can/cia402.hpp"

namespace nearfar::drivers::can {

enum class Side : std::uint8_t { left = 0, right = 1 };

struct DriveConfig {
  std::uint8_t node_id = 1;
  bool inverted = false;  // mounted mirrored: robot-forward is negative drive counts
};

struct MasterConfig {
  std::uint8_t master_node_id = 127;  // heartbeat on 0x700 + id
  DriveConfig left{1, false};
  DriveConfig right{2, true};
  double counts_per_m = 0;     // drive counts per metre of wheel surface; no default: must be set
  double max_speed_mps = 1.5;  // command() clamps to +-this
  double acceleration_mps2 = 1.0;             // 0x6083
  double deceleration_mps2 = 1.5;             // 0x6084
  double quick_stop_deceleration_mps2 = 3.0;  // 0x6085
  std::int64_t cycle_period_ns = 10'000'000;
  std::int64_t master_heartbeat_period_ns = 20'000'000;
  std::int64_t drive_heartbeat_period_ns = 20'000'000;   // written to 0x1017 (whole ms)
  std::int64_t drive_heartbeat_timeout_ns = 60'000'000;  // silence that faults a drive
  std::int64_t drive_consumer_time_ns = 60'000'000;      // written to 0x1016:1 (whole ms)
  std::int64_t sdo_timeout_ns = 50'000'000;
  int sdo_retries = 2;  // attempts after the first
  std::int64_t boot_timeout_ns = 3'000'000'000;
  std::int64_t step_timeout_ns = 500'000'000;  // per power-state-machine step
};
// Throws std::invalid_argument naming the first bad field and its rule.
void validate(const MasterConfig& config);

enum class MasterState : std::uint8_t {
  idle,           // constructed, start() not called
  booting,        // waiting for boot-up heartbeats
  configuring,    // SDO configuration
  enabling,       // NMT started, stepping the power state machine
  operational,    // both drives in operation enabled; command() acts
  quick_stopped,  // quick_stop() was called; enable() to resume
  disabled,       // disable() was called; enable() to resume
  fault,          // see fault_kind(), fault_code(), fault_detail(); reset_fault() to resume
};
std::string_view to_string(MasterState state) noexcept;

enum class FaultKind : std::uint8_t {
  none,
  boot_timeout,            // code 0
  sdo_timeout,             // code 0x05040000
  sdo_abort,               // code = the abort code
  not_cia402,              // code = 0x1000 as read
  enable_timeout,          // code = the statusword the drive was stuck with
  drive_fault,             // EMCY or statusword fault; code = the EMCY code (0 if none came)
  drive_left_enabled,      // left operation enabled without a fault; code = statusword
  drive_left_operational,  // heartbeat NMT state other than operational; code = that state
  drive_rebooted,          // boot-up heartbeat after NMT start; code 0
  heartbeat_lost,          // code 0x8130
  bus_off,                 // code 0
};
std::string_view to_string(FaultKind kind) noexcept;

enum class EnableStep : std::uint8_t {
  wait_status,  // a statusword after NMT start / the request
  fault_reset,
  disable_voltage,
  shutdown,
  switch_on,
  enable_operation,
  done,
};
std::string_view to_string(EnableStep step) noexcept;

struct DriveView {
  std::uint8_t node_id = 0;
  DriveState state = DriveState::unknown;  // from the last statusword
  std::uint16_t statusword = 0;
  std::int32_t velocity_actual = 0;  // counts/s, the drive's sign
  std::int32_t position_actual = 0;  // counts, the drive's sign
  std::uint16_t last_emcy_code = 0;
  bool heartbeat_seen = false;             // a heartbeat since bring-up began and none missed since
  NmtState nmt_state = NmtState::boot_up;  // from the last heartbeat
  std::int64_t last_heartbeat_ns = 0;
  std::int64_t last_tpdo_ns = 0;
  EnableStep step = EnableStep::wait_status;
};

struct MasterStats {
  std::uint64_t sdo_timeouts = 0, sdo_aborts = 0, heartbeat_losses = 0, emcys = 0;
  std::uint64_t tx_queue_full = 0, tx_bus_down = 0;  // sends refused by the transport
  std::uint64_t error_frames = 0, crtl_overflows = 0, bus_offs = 0, bus_recoveries = 0;
  std::uint64_t commands_ignored = 0;    // command() while not operational
  std::uint64_t commands_nonfinite = 0;  // NaN/inf speeds (taken as 0)
  std::uint64_t bad_frames = 0;          // frames on a drive's COB-IDs that did not decode
  std::uint64_t cycles = 0, tpdos = 0;
};

// A fixed-capacity text, so that a fault detail never allocates. Truncates.
class FixedText {
 public:
  void clear() noexcept { size_ = 0; }
  FixedText& add(std::string_view s) noexcept;
  FixedText& add_dec(std::int64_t v) noexcept;
  FixedText& add_hex(std::uint32_t v, int digits) noexcept;  // "0x" + digits
  std::string_view view() const noexcept { return {buf_.data(), size_}; }

 private:
  std::array<char, 200> buf_{};
  std::size_t size_ = 0;
};

class Cia402Master {
 public:
  // The transport must outlive the master. Throws std::invalid_argument (see validate()).
  Cia402Master(Transport& bus, const MasterConfig& config);

  // (Re)runs the whole bring-up from NMT reset communication, from any state; clears a fault.
  // No heap allocation.
  void start(std::int64_t now_ns);
  // Handles received frames, sends the heartbeat, SDOs and the cycle that are due, checks the
  // timeouts. Call every ~1 ms. No heap allocation.
  void step(std::int64_t now_ns);

  // Target wheel surface speeds, + forward on both sides; clamped to max_speed_mps, sent from
  // the next cycle on. Only in operational: otherwise ignored (counted in
  // stats().commands_ignored), returns false, and nothing moves. No heap allocation.
  bool command(double left_mps, double right_mps);
  // Quick stop to both drives at once (then every cycle); state quick_stopped (a fault stays
  // a fault). Aborts a bring-up in progress. No heap allocation.
  void quick_stop();
  // Disable voltage to both drives at once; state disabled (a fault stays). No heap allocation.
  void disable();
  // From quick_stopped / disabled: re-runs the enable steps (the whole bring-up if it had been
  // aborted). Returns false (and does nothing) in any other state but operational.
  // No heap allocation.
  bool enable(std::int64_t now_ns);
  // From fault: fault reset (rising edge of controlword bit 7) and the enable steps; the whole
  // bring-up instead after a fault that may have cost a drive its configuration (boot, SDO,
  // heartbeat, reboot, NMT state, bus-off). Returns false if not in fault. If the drive's
  // fault cause persists, the fault-reset step times out and the master faults again.
  // No heap allocation.
  bool reset_fault(std::int64_t now_ns);

  MasterState state() const noexcept { return state_; }
  const DriveView& drive(Side side) const noexcept { return d(side).view; }
  // Wheel travel since construction (m) and speed (m/s), + forward, from TPDO2 / TPDO1.
  // Travel accumulates position differences, so it stays continuous across a drive's reboot.
  double travel_m(Side side) const noexcept;
  double speed_mps(Side side) const noexcept;
  std::int64_t newest_tpdo_ns() const noexcept { return newest_tpdo_ns_; }
  FaultKind fault_kind() const noexcept { return fault_kind_; }
  std::uint32_t fault_code() const noexcept { return fault_code_; }
  std::string_view fault_detail() const noexcept { return fault_detail_.view(); }
  const MasterStats& stats() const noexcept { return stats_; }
  const MasterConfig& config() const noexcept { return config_; }

 private:
  struct SdoJob {
    bool upload = false;
    std::uint16_t index = 0;
    std::uint8_t sub = 0;
    std::uint32_t value = 0;
    std::uint8_t size = 0;
  };
  static constexpr std::size_t kMaxJobs = 40;
  enum class Phase : std::uint8_t { idle, wait_boot, configuring, configured, started };
  struct Drive {
    DriveConfig cfg;
    std::string_view name;
    int sign = 1;
    DriveView view;
    std::array<SdoJob, kMaxJobs> jobs{};
    std::size_t job_count = 0;
    Phase phase = Phase::idle;
    bool nmt_pending = false;
    NmtCommand nmt_command = NmtCommand::reset_communication;
    std::size_t job = 0;
    int attempt = 0;
    bool sdo_waiting = false;
    std::int64_t sdo_deadline_ns = 0;
    bool hb_monitor = false, hb_lost = false, hb_operational_seen = false;
    std::int64_t hb_ref_ns = 0;       // the last heartbeat, or when monitoring began
    bool status_since_start = false;  // a TPDO1 since NMT start
    bool commanded = false, cycle_since_step = false, fresh = false;
    std::int64_t step_start_ns = 0;
    std::uint16_t emcy_since_enable = 0;
    std::uint16_t controlword = 0;
    std::int32_t target = 0;
    bool position_valid = false;
    std::int32_t last_position = 0;
    std::int64_t travel_counts = 0;
  };

  Drive& d(Side s) noexcept { return drives_[static_cast<std::size_t>(s)]; }
  const Drive& d(Side s) const noexcept { return drives_[static_cast<std::size_t>(s)]; }
  void build_jobs(Drive& drive) const;

  void handle(const Frame& frame, std::int64_t now_ns);
  void on_error_frame(const Frame& frame, std::int64_t now_ns);
  void on_heartbeat(Drive& drive, const Heartbeat& hb, std::int64_t now_ns);
  void on_emcy(Drive& drive, const Emcy& emcy);
  void on_sdo(Drive& drive, const SdoMessage& m, std::int64_t now_ns);
  void on_status(Drive& drive, const DriveStatusPdo& pdo, std::int64_t stamp_ns);
  void on_position(Drive& drive, const DrivePositionPdo& pdo, std::int64_t stamp_ns);

  void send_sdo(Drive& drive, std::int64_t now_ns);
  void send_nmt(Drive& drive);
  void check_timeouts(std::int64_t now_ns);
  void advance_bring_up(std::int64_t now_ns);
  void advance_enable(Drive& drive, std::int64_t now_ns);
  void begin_enable(std::int64_t now_ns);
  void set_step(Drive& drive, EnableStep step, std::int64_t now_ns);
  void send_cycle(std::int64_t now_ns);
  unsigned send_commands();  // RPDO1 to both, now; bit i set: drive i's went out
  void hold_both(std::uint16_t controlword);
  void fail(FaultKind kind, std::uint32_t code, const Drive* drive);  // quick stop + latch
  void latch(FaultKind kind, std::uint32_t code, const Drive* drive);
  FixedText& detail_for(const Drive& drive);  // "node N (side)"
  void enter_bus_off();
  void recover(std::int64_t now_ns);
  SendResult send(const Frame& frame);

  Transport& bus_;
  MasterConfig config_;
  std::array<Drive, 2> drives_{};
  MasterState state_ = MasterState::idle;
  bool started_ = false;  // NMT start sent: the cycle runs
  bool bus_off_ = false, recover_by_itself_ = false;
  std::int64_t bring_up_start_ns_ = 0;
  std::int64_t next_cycle_ns_ = 0, next_heartbeat_ns_ = 0;
  bool heartbeat_started_ = false;
  std::int64_t newest_tpdo_ns_ = 0;
  FaultKind fault_kind_ = FaultKind::none;
  std::uint32_t fault_code_ = 0;
  std::uint8_t fault_node_ = 0;
  FixedText fault_detail_;
  MasterStats stats_;
};

}  // namespace nearfar::drivers::can
