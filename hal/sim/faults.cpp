// Fault validation and the --fault command-line form. Runtime behaviour is the simulator's.
#include "hal/sim/faults.hpp"

#include <array>
#include <charconv>
#include <cmath>
#include <stdexcept>

namespace nearfar::sim {
namespace {

struct DeviceFaults {
  std::string_view device;
  std::array<std::string_view, 4> kinds;  // unused slots are empty
};

// The one table of what can go wrong with which device; README and messages derive from it.
constexpr std::array<DeviceFaults, 5> kDevices{{
    {"camera", {"drop", "freeze", "noise", "disconnect"}},
    {"laser", {"drop", "freeze", "noise", "disconnect"}},
    {"drive", {"fault", "disconnect", "", ""}},
    {"pose", {"freeze", "noise", "disconnect", ""}},
    {"bumper", {"freeze", "disconnect", "", ""}},
}};

const DeviceFaults* find_device(std::string_view device) {
  for (const DeviceFaults& d : kDevices) {
    if (d.device == device) return &d;
  }
  return nullptr;
}

constexpr std::string_view kForm = "DEVICE:KIND@START[+DURATION][,p=PROB][,x=MAGNITUDE]";

[[noreturn]] void bad(std::string_view arg, const std::string& what) {
  throw std::invalid_argument("--fault '" + std::string(arg) + "': " + what);
}

// Parses the whole of `text` as a finite number; `what` names the field for the message.
double number(std::string_view arg, std::string_view text, std::string_view what) {
  double v = 0.0;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, v);
  if (text.empty() || ec != std::errc{} || ptr != end || !std::isfinite(v)) {
    bad(arg, std::string(what) + " '" + std::string(text) + "' is not a number (expected " +
                 std::string(kForm) + ")");
  }
  return v;
}

// The '+' that starts DURATION, skipping the sign of an exponent ("1e+3").
std::size_t duration_plus(std::string_view s) {
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '+' && !(i > 0 && (s[i - 1] == 'e' || s[i - 1] == 'E'))) return i;
  }
  return std::string_view::npos;
}

}  // namespace

bool fault_device_valid(std::string_view device) {
  return find_device(device) != nullptr;
}

bool fault_kind_valid(std::string_view device, std::string_view kind) {
  const DeviceFaults* d = find_device(device);
  if (d == nullptr || kind.empty()) return false;
  for (std::string_view k : d->kinds) {
    if (k == kind) return true;
  }
  return false;
}

std::string fault_devices() {
  std::string s;
  for (const DeviceFaults& d : kDevices) s += (s.empty() ? "" : ", ") + std::string(d.device);
  return s;
}

std::string fault_kinds(std::string_view device) {
  std::string s;
  const DeviceFaults* d = find_device(device);
  if (d == nullptr) return s;
  for (std::string_view k : d->kinds) {
    if (!k.empty()) s += (s.empty() ? "" : ", ") + std::string(k);
  }
  return s;
}

FaultSpec parse_fault_arg(std::string_view arg) {
  FaultSpec f;
  f.origin = "--fault";
  const std::size_t comma = arg.find(',');
  const std::string_view head = arg.substr(0, comma);
  const std::size_t colon = head.find(':'), at = head.find('@');
  if (colon == std::string_view::npos || at == std::string_view::npos || at < colon) {
    bad(arg, "expected " + std::string(kForm) + ", e.g. camera:freeze@10+2");
  }
  f.device = std::string(head.substr(0, colon));
  f.kind = std::string(head.substr(colon + 1, at - colon - 1));
  if (!fault_device_valid(f.device)) {
    bad(arg, "unknown device '" + f.device + "' (valid: " + fault_devices() + ")");
  }
  if (!fault_kind_valid(f.device, f.kind)) {
    bad(arg, f.device + " has no fault kind '" + f.kind + "' (valid for " + f.device + ": " +
                 fault_kinds(f.device) + ")");
  }

  const std::string_view times = head.substr(at + 1);
  const std::size_t plus = duration_plus(times);
  f.start_s = number(arg, times.substr(0, plus), "START");
  if (f.start_s < 0.0) bad(arg, "START must be >= 0 s");
  if (plus != std::string_view::npos) {
    f.duration_s = number(arg, times.substr(plus + 1), "DURATION");
    if (f.duration_s <= 0.0) bad(arg, "DURATION must be > 0 s");
  }

  bool seen_p = false, seen_x = false;
  std::string_view rest = comma == std::string_view::npos ? "" : arg.substr(comma + 1);
  while (comma != std::string_view::npos) {
    const std::size_t next = rest.find(',');
    const std::string_view opt = rest.substr(0, next);
    if (opt.size() >= 2 && opt.substr(0, 2) == "p=") {
      if (seen_p) bad(arg, "p= given twice");
      seen_p = true;
      f.probability = number(arg, opt.substr(2), "PROB");
      if (f.probability < 0.0 || f.probability > 1.0) bad(arg, "p must be in [0, 1]");
    } else if (opt.size() >= 2 && opt.substr(0, 2) == "x=") {
      if (seen_x) bad(arg, "x= given twice");
      seen_x = true;
      f.magnitude = number(arg, opt.substr(2), "MAGNITUDE");
      if (f.magnitude < 0.0) bad(arg, "x must be >= 0");
    } else {
      bad(arg, "unknown option '" + std::string(opt) + "' (valid: p=PROB, x=MAGNITUDE; form " +
                   std::string(kForm) + ")");
    }
    if (next == std::string_view::npos) break;
    rest = rest.substr(next + 1);
  }
  return f;
}

}  // namespace nearfar::sim
