#pragma once
// The lifecycle every device shares (after ros2_control's hardware lifecycle):
//   unconfigured --configure()--> inactive --activate()--> active --deactivate()--> inactive
//   any --(device error)--> fault --recover()--> unconfigured/inactive (backend decides)
// Reads never block and never allocate; they say whether they returned something new.
#include <array>
#include <cstdint>
#include <cstdio>
#include <string_view>

namespace nearfar::hal {

enum class Health : std::uint8_t { unconfigured, inactive, active, fault };

constexpr std::string_view to_string(Health h) {
  switch (h) {
    case Health::unconfigured:
      return "unconfigured";
    case Health::inactive:
      return "inactive";
    case Health::active:
      return "active";
    case Health::fault:
      return "fault";
  }
  return "?";
}

// Fixed-size so that status can be copied on the real-time path.
struct DeviceStatus {
  Health health = Health::unconfigured;
  std::uint32_t fault_code = 0;   // backend-specific (e.g. a CiA 402 EMCY code); 0 = none
  std::uint64_t errors = 0;       // count of recoverable errors since start (bad frames, ...)
  std::array<char, 96> detail{};  // human-readable, NUL-terminated

  void set_detail(std::string_view text) {
    const std::size_t n = text.size() < detail.size() - 1 ? text.size() : detail.size() - 1;
    for (std::size_t i = 0; i < n; ++i) detail[i] = text[i];
    detail[n] = '\0';
  }
  std::string_view detail_view() const { return std::string_view(detail.data()); }
};

class Device {
 public:
  virtual ~Device() = default;
  virtual std::string_view name() const = 0;
  // Start-up calls; false means the device refused (see status().detail). May allocate/block.
  virtual bool configure() = 0;
  virtual bool activate() = 0;
  virtual void deactivate() = 0;
  // Leaves fault if the cause is gone (reconnect, fault reset); false while it persists.
  virtual bool recover() = 0;
  virtual DeviceStatus status() const = 0;
};

}  // namespace nearfar::hal
