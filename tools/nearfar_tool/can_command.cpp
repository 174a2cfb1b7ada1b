// nearfar-tool can-up --config FILE [--interface IF]: the drive bus set-up that
// systemd/nearfar-can.service runs before nearfard: devices.drive.bitrate and .restart_ms from
// the robot configuration, then the link up, through drivers/can/can_link.hpp (the libsocketcan
// equivalent of `ip link set can0 type can bitrate 500000 restart-ms 100 && ip link set can0 up`).
//
// Idempotent: a link already up at the configured bitrate and restart-ms is left alone (never
// bounced under a running nearfard). A link up with other settings is taken down, set and brought
// up again, with a warning naming both. vcan (no controller settings) is just brought up.
// Exit codes: 0 ok, 1 the link could not be configured, 2 bad configuration or arguments.
// Under systemd (JOURNAL_STREAM set) lines carry "<N>" syslog priorities for the journal.
#include <libsocketcan.h>
#include <net/if.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <fstream>
#include <stdexcept>
#include <string>

#include "drivers/can/can_link.hpp"
#include "firmware/robot_config.hpp"
#include "tools/nearfar_tool/commands.hpp"

namespace nearfar::tool {
namespace {

namespace can = nearfar::drivers::can;

enum class Level { error = 3, warning = 4, info = 6 };

void say(Level level, const std::string& text) {
  // journald turns a leading "<N>" into the priority; on a terminal it would only be noise.
  static const bool journal = std::getenv("JOURNAL_STREAM") != nullptr;
  std::FILE* out = level == Level::info ? stdout : stderr;
  if (journal) std::fprintf(out, "<%d>", static_cast<int>(level));
  std::fprintf(out, "nearfar-tool can-up: %s\n", text.c_str());
  std::fflush(out);
}

struct Wanted {
  std::string ifname;
  std::string origin;  // where the name and settings came from, for every error message
  std::uint32_t bitrate = 0;
  std::uint32_t restart_ms = 0;
};

// CanLink sets but does not read back the bit timing or restart-ms; these do, for the
// "already configured" check. false when the kernel did not answer.
bool current_bitrate(const std::string& ifname, std::uint32_t& bitrate) {
  can_bittiming bt{};
  if (::can_get_bittiming(ifname.c_str(), &bt) != 0) return false;
  bitrate = bt.bitrate;
  return true;
}

bool current_restart_ms(const std::string& ifname, std::uint32_t& ms) {
  return ::can_get_restart_ms(ifname.c_str(), &ms) == 0;
}

bool link_is_up(const std::string& ifname) {
  std::ifstream in("/sys/class/net/" + ifname + "/flags");
  std::string flags;
  in >> flags;
  return (std::strtoul(flags.c_str(), nullptr, 16) & IFF_UP) != 0;
}

// The kernel stores the bitrate its bit timing really achieves, which for a controller clock
// that cannot divide down exactly differs slightly from the one asked for. Within 0.5% it is the
// same bus (CAN nodes tolerate more than that between them), so it is not "misconfigured".
bool same_bitrate(std::uint32_t actual, std::uint32_t wanted) {
  const std::uint64_t diff = actual > wanted ? actual - wanted : wanted - actual;
  return diff * 200 <= wanted;
}

std::string settings(std::uint32_t bitrate, std::uint32_t restart_ms) {
  return std::to_string(bitrate) + " bit/s, restart-ms " + std::to_string(restart_ms);
}

int fail(const std::string& message, const Wanted& w) {
  say(Level::error, message + " (" + w.origin + ")");
  return 1;
}

int configure(const Wanted& w, const std::string& config_path) {
  can::CanLink link(w.ifname);
  if (::if_nametoindex(w.ifname.c_str()) == 0)
    return fail(w.ifname +
                    ": no such network interface: is the CAN adapter connected and its driver "
                    "loaded? `ip -details link show` lists the interfaces",
                w);

  const can::StateResult st = link.state();
  if (!st && st.error == can::LinkError::no_controller) {
    // vcan: nothing to set. Bringing up a link that is up already is harmless.
    if (const can::LinkResult up = link.start(); !up) return fail(up.message, w);
    say(Level::info, w.ifname + ": virtual CAN without controller settings; link up");
    return 0;
  }
  if (!st) return fail(st.message, w);

  std::uint32_t have_bitrate = 0, have_restart = 0;
  const bool known_bitrate = current_bitrate(w.ifname, have_bitrate);
  const bool known_restart = current_restart_ms(w.ifname, have_restart);
  if (link_is_up(w.ifname)) {
    if (known_bitrate && known_restart && same_bitrate(have_bitrate, w.bitrate) &&
        have_restart == w.restart_ms) {
      say(Level::info, w.ifname + ": already up at " + settings(have_bitrate, have_restart) +
                           ", state " + can::to_string(st.state) + "; nothing to do");
      return 0;
    }
    say(Level::warning,
        w.ifname + ": up at " +
            (known_bitrate ? std::to_string(have_bitrate) + " bit/s" : "an unknown bitrate") +
            ", restart-ms " + (known_restart ? std::to_string(have_restart) : "unknown") +
            "; taking it down to set " + settings(w.bitrate, w.restart_ms) + " from " +
            config_path);
    if (const can::LinkResult down = link.stop(); !down) return fail(down.message, w);
  }

  if (const can::LinkResult r = link.set_bitrate(w.bitrate); !r) return fail(r.message, w);
  if (const can::LinkResult r = link.set_restart_ms(w.restart_ms); !r) {
    // Some drivers cannot restart themselves after bus-off (EOPNOTSUPP). The bus still works,
    // only a bus-off then needs `ip link set IF type can restart`: a warning, not a failure.
    if (r.error != can::LinkError::failed) return fail(r.message, w);
    say(Level::warning, r.message + "; continuing without automatic bus-off restart");
  }
  if (const can::LinkResult r = link.start(); !r) return fail(r.message, w);

  std::uint32_t now_bitrate = w.bitrate;
  current_bitrate(w.ifname, now_bitrate);
  std::string note;
  if (now_bitrate != w.bitrate)
    note = " (the controller's clock gives " + std::to_string(now_bitrate) + " bit/s for the " +
           std::to_string(w.bitrate) + " configured)";
  say(Level::info,
      w.ifname + ": up at " + settings(now_bitrate, w.restart_ms) + " from " + config_path + note);
  return 0;
}

}  // namespace

int can_up_command(const Args& args) {
  const std::string config_path = args.get("--config");
  if (config_path.empty()) {
    say(Level::error,
        "--config: needs the robot configuration file (an empty path would mean "
        "the built-in defaults)");
    return 2;
  }
  const std::string cli_ifname = args.get_or("--interface", "");  // "" = the configuration's
  Wanted w;
  try {
    const firmware::RobotConfig config = firmware::load_robot_config(config_path);
    const firmware::DriveDeviceConfig& drive = config.devices.drive;
    w.ifname = cli_ifname.empty() ? drive.interface : cli_ifname;
    // parse_device_config has bounded both (bitrate 10k..1M bit/s, restart 0..10 s).
    w.bitrate = static_cast<std::uint32_t>(drive.bitrate);
    w.restart_ms = static_cast<std::uint32_t>(drive.restart_ns / 1'000'000);
    w.origin = (cli_ifname.empty() ? "devices.drive.interface, bitrate and restart_ms in "
                                   : "--interface; bitrate and restart_ms in ") +
               config_path;
  } catch (const std::exception& e) {
    say(Level::error, "configuration " + config_path + ": " + e.what());
    return 2;
  }
  try {
    can::CanLink check(w.ifname);  // an empty or over-long name is a configuration error
  } catch (const std::invalid_argument& e) {
    say(Level::error, std::string(e.what()) + " (" + w.origin + ")");
    return 2;
  }
  try {
    return configure(w, config_path);
  } catch (const std::exception& e) {  // CanLink's std::invalid_argument; allocation failures
    return fail(w.ifname + ": " + e.what(), w);
  }
}

}  // namespace nearfar::tool
