#pragma once
#include <cstdint>

#include "hal/device.hpp"

namespace nearfar::hal {

struct BumperState {
  std::int64_t stamp_ns = 0;
  bool pressed = false;
  std::uint64_t presses = 0;  // rising edges since start
  std::uint64_t seq = 0;
};

class Bumper : public Device {
 public:
  virtual bool read_latest(BumperState& out) = 0;
};

}  // namespace nearfar::hal
