#pragma once
// CAN link control through libsocketcan (rtnetlink): the bitrate, automatic restart after
// bus-off, the controller state, a manual restart, and bringing the link up and down — what
// `ip link set can0 type can bitrate 500000 restart-ms 100` and `ip -details link show can0` do.
//
// Every call returns a LinkResult whose message names the interface, the operation and why it
// failed, and whose `error` sorts the failure, so that the composition root can tell "this is
// vcan, there is no bitrate to set" (error == no_controller: expected in the QEMU guest and on
// the host bus, not a fault) from a real fault. libsocketcan does not reliably set errno, so a
// failure is explained by probing the interface (does it exist, is it ARPHRD_CAN, does it have
// controller settings) rather than by errno alone.
//
// Start-up only: these calls talk netlink, allocate, and may block briefly; never on the
// real-time path. Changing the bitrate needs the link down and CAP_NET_ADMIN.
#include <cstdint>
#include <string>

namespace nearfar::drivers::can {

// The kernel's enum can_state (linux/can/netlink.h), plus unknown for "could not read it".
enum class CanState : std::uint8_t {
  error_active,   // error counters < 96: normal
  error_warning,  // < 128
  error_passive,  // < 256: the node no longer sends active error flags
  bus_off,        // >= 256: the controller has left the bus
  stopped,        // the link is down
  sleeping,
  unknown,
};
const char* to_string(CanState s);

enum class LinkError : std::uint8_t {
  none,
  no_interface,   // the name does not exist
  not_can,        // it exists but is not a CAN interface
  no_controller,  // a CAN interface without controller settings: vcan (bitrate, restart-ms
                  // and state do not apply)
  busy,           // the kernel refused in this state (bitrate while up; restart when not bus-off
                  // or with automatic restart on)
  permission,     // needs CAP_NET_ADMIN
  failed,         // anything else (message says what)
};
const char* to_string(LinkError e);

struct LinkResult {
  bool ok = false;
  LinkError error = LinkError::none;
  std::string message;  // "can0: set bitrate 500000: ..." on failure, empty on success
  explicit operator bool() const { return ok; }
};

struct StateResult : LinkResult {
  CanState state = CanState::unknown;
};

class CanLink {
 public:
  // Throws std::invalid_argument for an empty name or one longer than IFNAMSIZ - 1.
  explicit CanLink(std::string ifname);

  // The nominal bitrate in bit/s (the driver picks the timing, as `ip ... bitrate` does). Throws
  // std::invalid_argument for 0 or above 1 Mbit/s (classic CAN's limit).
  LinkResult set_bitrate(std::uint32_t bitrate);
  // Automatic restart this long after bus-off; 0 turns it off (restart() is then the way back).
  LinkResult set_restart_ms(std::uint32_t ms);
  StateResult state() const;
  // A manual restart from bus-off (only when restart-ms is 0, as the kernel requires).
  LinkResult restart();
  LinkResult start();  // link up
  LinkResult stop();   // link down

  const std::string& name() const { return name_; }

 private:
  std::string name_;
};

}  // namespace nearfar::drivers::can
