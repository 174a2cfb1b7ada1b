// fuzz_canopen: the CAN input side. (a) Every decoder of drivers/can/canopen_codec.hpp on every
// frame the input makes (canopen_checks.hpp); what the master sends must decode too. (b) A
// Cia402Master on an InprocBus, fed a stream of arbitrary frames (COB-IDs biased towards the
// drives' heartbeat, EMCY, TPDO and SDO responses), controller error frames, bus-off and
// restart, its own API calls and simulated time; optionally with two DriveEmulators on the bus
// as the drives, so that the master gets to operational and the fuzz frames hit it there.
// Checked, beyond crashes (cia402_master.hpp):
// - no motion unless commanded: an RPDO1 with a non-zero target velocity is sent only after
//   command() returned true, with the target that command asked for (clamped, counts_per_m,
//   the side's sign) and the enable-operation controlword, and never once the master has left
//   operational (quick stop, disable, fault, restart) until the next successful command();
// - command() acts exactly in operational; operational is reached only through enabling, with
//   NMT start sent to both drives and both reporting operation enabled;
// - nothing but the master's heartbeat before start(); every frame it sends decodes;
// - state fault exactly when fault_kind() is not none, the first fault's kind stays, and the
//   fault detail is non-empty;
// - no heap allocation in any call after construction (master and emulators).
//
// Input: byte 0 = setup (bit 0: drive emulators on the bus; bit 1: left drive inverted; bit 2:
// right drive not inverted), then ops of one byte each plus arguments (missing bytes read 0):
//   0      raw frame: id (2 bytes, 11 bits), flags (DLC 0..15, bit 4 RTR, 5 extended), 8 data
//   1..5   frame on 0x700 / 0x180 / PDO / 0x580 / 0x080 + node: node, [PDO: k, for
//          0x180 + 0x80 k, i.e. TPDO1..4 and RPDO1..4], flags, 8 data
//   6      SDO answer to the node's last request: node, mode (0 the right answer, 1 value,
//          2 abort, 3 wrong index), 4 value bytes
//   7      TPDO1 with a drive state: node, state (low 3 bits; the rest: extra status bits),
//          velocity (2 bytes)
//   8      heartbeat: node, state (low 2 bits; bit 6 raw byte; bit 7 toggle)
//   9      time: 1..256 ms in 1 ms steps
//   10     command(left, right): 2 bytes, each /64 m/s (0x7F = +inf, 0x80 = NaN)
//   11..14 quick_stop(), disable(), enable(), reset_fault()
//   15     start() / bus_off() / restart() / controller error frame (id, 8 data)
// A node byte names the left drive (v & 3 == 0), the right (1), the master (2), or v >> 2.
#include <sanitizer/allocator_interface.h>
#include <sanitizer/common_interface_defs.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <optional>

#include "drivers/can/cia402.hpp"
#include "drivers/can/cia402_drive_emulator.hpp"
#include "drivers/can/cia402_master.hpp"
#include "drivers/can/inproc_bus.hpp"
#include "tests/fuzz/canopen_checks.hpp"
#include "tests/fuzz/fuzz_check.hpp"

namespace {

using namespace nearfar::drivers::can;
using nearfar::fuzz::check_decoders;

constexpr std::uint8_t kLeft = 1, kRight = 2, kMaster = 127;
constexpr double kCountsPerM = 20000;
constexpr std::int64_t kMs = 1'000'000;

bool g_trace = false;  // FUZZ_TRACE=1: print the master's state changes (to check seeds)

// Allocations counted while `g_counting`, through the sanitizer's malloc hook (operator new
// included): replacing operator new would take ASan's new/delete checks away. Per thread:
// libFuzzer's RSS-watch thread allocates now and then.
thread_local bool g_counting = false;
thread_local std::size_t g_allocations = 0;
void on_malloc(const volatile void*, std::size_t) {
  if (!g_counting) return;
  ++g_allocations;
  if (g_trace) __sanitizer_print_stack_trace();  // where it allocated
}
void on_free(const volatile void*) {}

template <typename F>
void no_alloc(const F& f) {
  g_allocations = 0;
  g_counting = true;
  f();
  g_counting = false;
  FUZZ_CHECK(g_allocations == 0);
}

struct Input {
  const std::uint8_t* p;
  std::size_t n;
  std::uint8_t byte() {
    if (n == 0) return 0;
    --n;
    return *p++;
  }
  std::uint16_t u16() { return static_cast<std::uint16_t>(byte() | (byte() << 8)); }
  std::uint32_t u32() { return u16() | (std::uint32_t{u16()} << 16); }
};

// The master's endpoint, plus controller error frames (InprocBus only makes bus-off and
// restarted ones; SocketCAN delivers any), keeping a copy of what the master sends (the bus does
// not say who sent a frame, and the input can remap an emulator's PDOs onto any COB-ID).
class MasterPort final : public Transport {
 public:
  explicit MasterPort(Transport& inner) : inner_(inner) {}
  SendResult send(const Frame& f) override {
    FUZZ_CHECK(sent_count < sent.size());  // hundreds of frames in one call: a flood
    sent[sent_count++] = f;
    return inner_.send(f);
  }
  bool receive(Frame& out) override {
    if (injected_) {
      out = *injected_;
      injected_.reset();
      return true;
    }
    return inner_.receive(out);
  }
  TransportStats stats() const override { return inner_.stats(); }
  void inject(const Frame& f) { injected_ = f; }

  std::array<Frame, 512> sent{};
  std::size_t sent_count = 0;

 private:
  Transport& inner_;
  std::optional<Frame> injected_;
};

struct Rig {
  std::int64_t now = 0;
  InprocBus bus{[this] { return now; }};
  InprocBus::Endpoint& fuzz = bus.attach(1);  // sends only: what it receives is dropped
  MasterPort port{bus.attach(1024)};
  MasterConfig config;
  std::unique_ptr<Cia402Master> master;
  std::unique_ptr<DriveEmulator> drives[2];

  // What the harness has seen and allowed.
  std::int32_t allowed_target[2] = {0, 0};  // non-zero: a command() asked for it
  bool nmt_started[2] = {false, false};
  bool ever_started = false;
  std::array<std::optional<SdoMessage>, 128> request_of{};
  MasterState state = MasterState::idle;
  FaultKind fault = FaultKind::none;
  bool fault_cleared = false;
  std::uint64_t recoveries = 0;

  int side_of(std::uint32_t node) const { return node == kLeft ? 0 : node == kRight ? 1 : -1; }

  std::int32_t expected_target(double mps, int side) const {
    if (!std::isfinite(mps)) mps = 0;
    mps = std::clamp(mps, -config.max_speed_mps, config.max_speed_mps);
    const int sign = (side == 0 ? config.left : config.right).inverted ? -1 : 1;
    return static_cast<std::int32_t>(std::lround(mps * config.counts_per_m)) * sign;
  }

  // A frame the master sent. It comes from the encoders: decoding it with the decoder of its
  // kind is enough (check_decoders is for the input's frames).
  void check_sent(const Frame& f) {
    FUZZ_CHECK(!f.error && !f.rtr && !f.extended);
    if (f.id == kCobHeartbeat + kMaster) {
      FUZZ_CHECK(decode_heartbeat(f).ok());
      return;
    }
    FUZZ_CHECK(ever_started);  // before start(): the heartbeat only
    if (f.id == kCobNmt) {
      const auto m = decode_nmt(f);
      FUZZ_CHECK(m.ok());
      const int s = side_of(m.value.node_id);
      FUZZ_CHECK(s >= 0);
      nmt_started[s] = m.value.command == NmtCommand::start;
    } else if (f.id == kCobSync) {
      FUZZ_CHECK(decode_sync(f).ok());
    } else if (f.id > kCobSdoRequest && f.id <= kCobSdoRequest + 127) {
      const auto m = decode_sdo_request(f);
      FUZZ_CHECK(m.ok() && side_of(m.value.node_id) >= 0);
      if (m.value.command != SdoCommand::abort) request_of[m.value.node_id] = m.value;
    } else {
      // NMT, SYNC, SDO requests, RPDO1 and the heartbeat: nothing else.
      const int s = side_of(f.id - kCobRpdo1);
      FUZZ_CHECK(f.id > kCobRpdo1 && f.id <= kCobRpdo1 + 127 && s >= 0);
      const auto m = decode_drive_command(f, static_cast<std::uint8_t>(f.id - kCobRpdo1));
      FUZZ_CHECK(m.ok());
      if (m.value.target_velocity != 0) {
        FUZZ_CHECK(m.value.target_velocity == allowed_target[s]);
        FUZZ_CHECK(m.value.controlword == cw::kEnableOperationCmd);
      }
    }
  }

  // After every call: the frames it sent, then the state it left.
  void check() {
    for (std::size_t i = 0; i < port.sent_count; ++i) check_sent(port.sent[i]);
    port.sent_count = 0;
    const MasterState now_state = master->state();
    if (now_state != MasterState::operational) allowed_target[0] = allowed_target[1] = 0;
    if (now_state == MasterState::operational) {
      FUZZ_CHECK(state == MasterState::enabling || state == MasterState::operational);
      FUZZ_CHECK(nmt_started[0] && nmt_started[1]);
      FUZZ_CHECK(master->drive(Side::left).state == DriveState::operation_enabled &&
                 master->drive(Side::right).state == DriveState::operation_enabled);
    }
    FUZZ_CHECK((now_state == MasterState::fault) == (master->fault_kind() != FaultKind::none));
    if (now_state == MasterState::fault) {
      FUZZ_CHECK(!master->fault_detail().empty() && master->fault_detail().size() <= 200);
      // start() and reset_fault() clear a fault, and so does the recovery from bus-off.
      const bool cleared = fault_cleared || master->stats().bus_recoveries != recoveries;
      if (state == MasterState::fault && !cleared) FUZZ_CHECK(master->fault_kind() == fault);
    }
    for (Side s : {Side::left, Side::right})
      FUZZ_CHECK(std::isfinite(master->travel_m(s)) && std::isfinite(master->speed_mps(s)));
    if (g_trace && (now_state != state || master->fault_kind() != fault))
      std::fprintf(stderr, "%8.3f s  %.*s  %.*s\n", static_cast<double>(now) / 1e9,
                   static_cast<int>(to_string(now_state).size()), to_string(now_state).data(),
                   static_cast<int>(master->fault_detail().size()), master->fault_detail().data());
    state = now_state;
    fault = master->fault_kind();
    fault_cleared = false;
    recoveries = master->stats().bus_recoveries;
  }

  void step() {
    for (auto& d : drives)
      if (d) no_alloc([&] { d->step(now); });
    no_alloc([&] { master->step(now); });
    check();
  }
};

std::uint8_t node_from(std::uint8_t v) {
  static constexpr std::uint8_t kNodes[] = {kLeft, kRight, kMaster};
  return (v & 3) < 3 ? kNodes[v & 3] : static_cast<std::uint8_t>(v >> 2);
}

Frame frame_from(Input& in, std::uint32_t id) {
  Frame f;
  f.id = id;
  const std::uint8_t flags = in.byte();
  f.len = flags & 0x0F;
  f.rtr = (flags & 0x10) != 0;
  f.extended = (flags & 0x20) != 0;
  if (f.extended) f.id |= static_cast<std::uint32_t>(flags & 0xC0) << 20;  // some 29-bit ids
  for (auto& b : f.data) b = in.byte();
  return f;
}

void send(Rig& rig, const Frame& f) {
  check_decoders(f);
  rig.fuzz.send(f);
}

double speed_from(std::uint8_t b) {
  if (b == 0x7F) return INFINITY;
  if (b == 0x80) return NAN;
  return static_cast<std::int8_t>(b) / 64.0;
}

void op(Rig& rig, Input& in) {
  Cia402Master& m = *rig.master;
  const std::uint8_t code = in.byte() & 0x0F;
  static constexpr std::uint32_t kBases[] = {kCobHeartbeat, kCobTpdo1, 0, kCobSdoResponse,
                                             kCobEmcy};
  switch (code) {
    case 0:
      send(rig, frame_from(in, in.u16() & 0x7FF));
      break;
    case 1:
    case 2:
    case 3:
    case 4:
    case 5: {
      const std::uint8_t node = node_from(in.byte());
      const std::uint32_t base = code == 3 ? kCobTpdo1 + 0x80u * (in.byte() & 7) : kBases[code - 1];
      send(rig, frame_from(in, base + node));
      break;
    }
    case 6: {
      const std::uint8_t node = node_from(in.byte());
      const std::uint8_t mode = in.byte() & 3;
      const std::uint32_t value = in.u32();
      const std::optional<SdoMessage>& r = rig.request_of[node & 0x7F];
      if (!r || !is_node_id(node)) break;
      const std::uint16_t index = static_cast<std::uint16_t>(r->index + (mode == 3));
      if (mode == 2) {
        send(rig, encode_sdo_abort(node, SdoDirection::to_client, index, r->subindex,
                                   static_cast<SdoAbortCode>(value)));
      } else if (r->command == SdoCommand::download) {
        send(rig, encode_sdo_download_response(node, index, r->subindex));
      } else {
        const bool device_type = r->index == kObjDeviceType && mode == 0;
        send(rig, encode_sdo_upload_response(node, index, r->subindex,
                                             device_type ? 0x00020192 : value, 4));
      }
      break;
    }
    case 7: {
      const std::uint8_t node = node_from(in.byte());
      const std::uint8_t s = in.byte();
      const auto word = static_cast<std::uint16_t>(state_bits(static_cast<DriveState>(s & 7)) |
                                                   ((s & 0xF8) << 4));
      const auto velocity = static_cast<std::int16_t>(in.u16());
      if (is_node_id(node)) send(rig, encode_drive_status(node, {word, velocity}));
      break;
    }
    case 8: {
      const std::uint8_t node = node_from(in.byte());
      const std::uint8_t s = in.byte();
      static constexpr NmtState kStates[] = {NmtState::boot_up, NmtState::stopped,
                                             NmtState::operational, NmtState::pre_operational};
      if (!is_node_id(node)) break;
      Frame f = encode_heartbeat(node, kStates[s & 3]);
      if (s & 0x40) f.data[0] = s & 0x7F;
      if (s & 0x80) f.data[0] |= 0x80;
      send(rig, f);
      break;
    }
    case 9: {
      const int ms = in.byte() + 1;
      for (int i = 0; i < ms; ++i) {
        rig.now += kMs;
        rig.step();
      }
      return;
    }
    case 10: {
      const double l = speed_from(in.byte()), r = speed_from(in.byte());
      const bool operational = m.state() == MasterState::operational;
      bool accepted = false;
      no_alloc([&] { accepted = m.command(l, r); });
      FUZZ_CHECK(accepted == operational);
      if (accepted) {
        rig.allowed_target[0] = rig.expected_target(l, 0);
        rig.allowed_target[1] = rig.expected_target(r, 1);
      }
      break;
    }
    case 11:
      no_alloc([&] { m.quick_stop(); });
      break;
    case 12:
      no_alloc([&] { m.disable(); });
      break;
    case 13:
      no_alloc([&] { m.enable(rig.now); });
      break;
    case 14:
      rig.fault_cleared = true;
      no_alloc([&] { m.reset_fault(rig.now); });
      break;
    case 15: {
      const std::uint8_t what = in.byte() & 3;
      if (what == 0) {
        rig.ever_started = rig.fault_cleared = true;
        no_alloc([&] { m.start(rig.now); });
      } else if (what == 1) {
        rig.bus.bus_off();
      } else if (what == 2) {
        rig.bus.restart();
      } else {
        Frame f = frame_from(in, in.u16() & 0x1FF);
        f.error = true;
        f.len = 8;
        rig.port.inject(f);
      }
      break;
    }
  }
  rig.check();  // what the call itself sent
  rig.step();
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  __sanitizer_install_malloc_and_free_hooks(on_malloc, on_free);
  g_trace = std::getenv("FUZZ_TRACE") != nullptr;
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Input in{data, size};
  const std::uint8_t setup = in.byte();
  Rig rig;
  rig.config.master_node_id = kMaster;
  rig.config.left = {kLeft, (setup & 2) != 0};
  rig.config.right = {kRight, (setup & 4) == 0};
  rig.config.counts_per_m = kCountsPerM;
  rig.master = std::make_unique<Cia402Master>(rig.port, rig.config);
  if (setup & 1) {
    for (int i = 0; i < 2; ++i) {
      DriveEmulatorConfig c;
      c.node_id = i == 0 ? kLeft : kRight;
      c.boot_time_ns = 20 * kMs;
      rig.drives[i] = std::make_unique<DriveEmulator>(rig.bus.attach(1024), c, 0);
    }
  }
  rig.step();
  // 10 s of simulated time covers the master's longest timeout (boot-up: 3 s) three times;
  // longer inputs would only be slower.
  while (in.n > 0 && rig.now < 10'000 * kMs) op(rig, in);
  return 0;
}
