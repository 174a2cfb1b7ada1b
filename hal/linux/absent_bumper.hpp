#pragma once
// The bumper of a robot that has none fitted (the configuration says so): a device that is
// always healthy, reports "not fitted" and never delivers a reading. The loop then has no
// contact sensing, only its maps; nothing pretends a contact state it cannot know.
#include "hal/bumper.hpp"

namespace nearfar::linux_hal {

class AbsentBumper final : public hal::Bumper {
 public:
  std::string_view name() const override { return "bumper"; }
  bool configure() override { return true; }
  bool activate() override { return true; }
  void deactivate() override {}
  bool recover() override { return true; }
  hal::DeviceStatus status() const override {
    hal::DeviceStatus s;
    s.health = hal::Health::active;
    s.set_detail("not fitted");
    return s;
  }
  bool read_latest(hal::BumperState&) override { return false; }
};

}  // namespace nearfar::linux_hal
