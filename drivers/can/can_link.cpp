#include "drivers/can/can_link.hpp"

#include <libsocketcan.h>
#include <net/if.h>
#include <net/if_arp.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <stdexcept>

namespace nearfar::drivers::can {
namespace {

// One whitespace-delimited value of /sys/class/net/<ifname>/<attr>; empty when unreadable.
std::string sysfs_value(const std::string& ifname, const char* attr) {
  std::ifstream in("/sys/class/net/" + ifname + "/" + attr);
  std::string v;
  in >> v;
  return v;
}

bool link_is_up(const std::string& ifname) {
  const std::string flags = sysfs_value(ifname, "flags");
  return (std::strtoul(flags.c_str(), nullptr, 16) & IFF_UP) != 0;
}

// A real CAN controller reports its clock over netlink; vcan has no controller data at all.
bool has_controller(const std::string& ifname) {
  can_clock clock{};
  return ::can_get_clock(ifname.c_str(), &clock) == 0;
}

CanState state_of(int s) {
  switch (s) {
    case CAN_STATE_ERROR_ACTIVE:
      return CanState::error_active;
    case CAN_STATE_ERROR_WARNING:
      return CanState::error_warning;
    case CAN_STATE_ERROR_PASSIVE:
      return CanState::error_passive;
    case CAN_STATE_BUS_OFF:
      return CanState::bus_off;
    case CAN_STATE_STOPPED:
      return CanState::stopped;
    case CAN_STATE_SLEEPING:
      return CanState::sleeping;
    default:
      return CanState::unknown;
  }
}

// What failure() should probe: whether the operation needs controller settings (vcan has none)
// and whether it needs the link down.
enum Needs : unsigned { kNothing = 0, kController = 1, kDown = 2 };

LinkResult success() {
  LinkResult r;
  r.ok = true;
  return r;
}

}  // namespace

const char* to_string(CanState s) {
  switch (s) {
    case CanState::error_active:
      return "error-active";
    case CanState::error_warning:
      return "error-warning";
    case CanState::error_passive:
      return "error-passive";
    case CanState::bus_off:
      return "bus-off";
    case CanState::stopped:
      return "stopped";
    case CanState::sleeping:
      return "sleeping";
    case CanState::unknown:
      break;
  }
  return "unknown";
}

const char* to_string(LinkError e) {
  switch (e) {
    case LinkError::none:
      return "none";
    case LinkError::no_interface:
      return "no such interface";
    case LinkError::not_can:
      return "not a CAN interface";
    case LinkError::no_controller:
      return "no CAN controller (vcan)";
    case LinkError::busy:
      return "busy";
    case LinkError::permission:
      return "permission denied";
    case LinkError::failed:
      break;
  }
  return "failed";
}

CanLink::CanLink(std::string ifname) : name_(std::move(ifname)) {
  if (name_.empty() || name_.size() >= IFNAMSIZ)
    throw std::invalid_argument("CanLink: ifname must be 1.." + std::to_string(IFNAMSIZ - 1) +
                                " characters (got \"" + name_ + "\")");
}

namespace {

LinkResult explain(const std::string& name, const std::string& what, int err, unsigned needs) {
  LinkResult r;
  auto set = [&](LinkError e, const std::string& why) {
    r.error = e;
    r.message = name + ": " + what + ": " + why;
    return r;
  };
  if (::if_nametoindex(name.c_str()) == 0) return set(LinkError::no_interface, "no such interface");
  const std::string type = sysfs_value(name, "type");
  if (!type.empty() && type != std::to_string(ARPHRD_CAN))
    return set(LinkError::not_can, "not a CAN interface (link type " + type + ", CAN is " +
                                       std::to_string(ARPHRD_CAN) + ")");
  if ((needs & kController) && !has_controller(name))
    return set(LinkError::no_controller,
               "no CAN controller settings (a virtual vcan interface has no bitrate, restart-ms "
               "or controller state; nothing to do, not a fault)");
  if (err == EPERM || err == EACCES)
    return set(LinkError::permission, "permission denied (needs CAP_NET_ADMIN)");
  if ((needs & kDown) && link_is_up(name))
    return set(LinkError::busy,
               "the link is up; this can only change while it is down (stop() "
               "first)");
  if (err == EBUSY) return set(LinkError::busy, std::strerror(err));
  return set(LinkError::failed,
             err != 0 ? std::string(std::strerror(err)) : "libsocketcan reported a failure");
}

// Before libsocketcan is called: it prints its own complaints about a missing or non-CAN
// interface to stderr, and the answer here is clearer.
bool usable(const std::string& name) {
  if (::if_nametoindex(name.c_str()) == 0) return false;
  const std::string type = sysfs_value(name, "type");
  return type.empty() || type == std::to_string(ARPHRD_CAN);
}

}  // namespace

LinkResult CanLink::set_bitrate(std::uint32_t bitrate) {
  if (bitrate == 0 || bitrate > 1'000'000)
    throw std::invalid_argument("CanLink " + name_ + ": bitrate must be 1..1000000 bit/s (got " +
                                std::to_string(bitrate) + ")");
  const std::string what = "set bitrate " + std::to_string(bitrate);
  errno = 0;
  if (usable(name_) && ::can_set_bitrate(name_.c_str(), bitrate) == 0) return success();
  return explain(name_, what, errno, kController | kDown);
}

LinkResult CanLink::set_restart_ms(std::uint32_t ms) {
  errno = 0;
  if (usable(name_) && ::can_set_restart_ms(name_.c_str(), ms) == 0) return success();
  return explain(name_, "set restart-ms " + std::to_string(ms), errno, kController | kDown);
}

StateResult CanLink::state() const {
  StateResult r;
  int s = -1;
  errno = 0;
  if (usable(name_) && ::can_get_state(name_.c_str(), &s) == 0) {
    r.ok = true;
    r.state = state_of(s);
    return r;
  }
  static_cast<LinkResult&>(r) = explain(name_, "read the controller state", errno, kController);
  return r;
}

LinkResult CanLink::restart() {
  // libsocketcan refuses these cases too, but only on stderr; check first to say which.
  int raw = -1;
  errno = 0;
  if (!usable(name_) || ::can_get_state(name_.c_str(), &raw) != 0)
    return explain(name_, "restart (reading the state)", errno, kController);
  const CanState now = state_of(raw);
  if (now != CanState::bus_off) {
    LinkResult r;
    r.error = LinkError::busy;
    r.message = name_ + ": restart: the controller is " + to_string(now) +
                ", not bus-off; there is nothing to restart";
    return r;
  }
  std::uint32_t auto_ms = 0;
  if (::can_get_restart_ms(name_.c_str(), &auto_ms) == 0 && auto_ms > 0) {
    LinkResult r;
    r.error = LinkError::busy;
    r.message = name_ + ": restart: automatic restart every " + std::to_string(auto_ms) +
                " ms is on (set_restart_ms(0) for manual restarts)";
    return r;
  }
  errno = 0;
  if (::can_do_restart(name_.c_str()) == 0) return success();
  return explain(name_, "restart", errno, kController);
}

LinkResult CanLink::start() {
  errno = 0;
  if (usable(name_) && ::can_do_start(name_.c_str()) == 0) return success();
  return explain(name_, "start (link up)", errno, kNothing);
}

LinkResult CanLink::stop() {
  errno = 0;
  if (usable(name_) && ::can_do_stop(name_.c_str()) == 0) return success();
  return explain(name_, "stop (link down)", errno, kNothing);
}

}  // namespace nearfar::drivers::can
