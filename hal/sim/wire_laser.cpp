#include "hal/sim/wire_laser.hpp"

#include <stdlib.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <stdexcept>

namespace nearfar::sim {

WireLaser::WireLaser(const LaserParams& laser) : params_(laser) {
  if (laser.first_step < drivers::urg::kAmin || laser.last_step > drivers::urg::kAmax ||
      laser.first_step > laser.last_step)
    throw std::invalid_argument("laser: steps " + std::to_string(laser.first_step) + ".." +
                                std::to_string(laser.last_step) +
                                " must lie within the URG-04LX's 44..725 for --hal mixed");
  const char* tmp = std::getenv("TMPDIR");
  std::string templ = std::string(tmp && *tmp ? tmp : "/tmp") + "/nearfar-urg-XXXXXX";
  if (!mkdtemp(templ.data()))
    throw std::runtime_error("laser: cannot make a directory for the emulator's pty link: " +
                             templ);
  dir_ = templ;
  link_ = dir_ + "/ttyACM-urg";
  drivers::urg::UrgEmulatorParams p;
  p.boot_scip11 = true;  // the URG-04LX units that need the switch are the ones to model
  p.vv_quirk = true;
  p.link_path = link_;
  p.range_source = [this](std::int64_t t, std::span<std::uint16_t> r) { fill(t, r); };
  try {
    emu_ = std::make_unique<drivers::urg::UrgEmulator>(p);
  } catch (...) {
    std::filesystem::remove_all(dir_);
    throw;
  }
}

WireLaser::~WireLaser() {
  emu_.reset();
  std::error_code ec;
  std::filesystem::remove_all(dir_, ec);
}

void WireLaser::offer(const hal::RangeScan& scan, bool garble) {
  latest_ = scan;
  have_scan_ = true;
  if (garble) emu_->corrupt_next_scan_block();
}

void WireLaser::fill(std::int64_t, std::span<std::uint16_t> ranges_mm) const {
  for (std::size_t i = 0; i < ranges_mm.size(); ++i) {
    const int beam = drivers::urg::kAmin + static_cast<int>(i) - params_.first_step;
    std::uint16_t v = 0;
    if (have_scan_ && beam >= 0 && beam < latest_.count) {
      const float r = latest_.ranges[static_cast<std::size_t>(beam)];
      if (std::isfinite(r))
        v = static_cast<std::uint16_t>(std::clamp(std::lround(r * 1000.0f), 20L, 5600L));
      else if (r < 0.f)
        v = 1;
    }
    ranges_mm[i] = v;
  }
}

void WireLaser::step(std::int64_t t_ns, bool disconnected, bool frozen) {
  if (disconnected && !unplugged_) {
    emu_->unplug();
    unplugged_ = true;
  } else if (!disconnected && unplugged_) {
    emu_->replug();
    unplugged_ = false;
  }
  if (frozen) emu_->stall_until(t_ns + 1);
  if (!unplugged_) emu_->poll(t_ns);
}

}  // namespace nearfar::sim
