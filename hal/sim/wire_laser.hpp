#pragma once
// The simulated laser "on the wire": the laser model's scans served by a URG-04LX emulator on a
// pty, so that the firmware reads them through the real SCIP 2.0 driver (--hal mixed), as
// ArduPilot's SITL serves its simulated rangefinders over serial. The simulator's fault
// schedule acts on the wire: `disconnect` unplugs the emulator (the pty hangs up and the stable
// device link disappears, as udev removes /dev/serial/by-id/...), its end replugs a fresh unit
// that boots in SCIP 1.1; `freeze` stalls the unit (no replies, no scans); `drop` garbles a
// scan's checksum.
//
// Range coding (the emulator's, read back by hal/linux/urg_scanner): a return is its distance
// in mm (>= 20); "nothing within range" (+inf) is sent as 0, the code hal/linux maps back to
// +inf; "closer than the minimum" (-inf) as 1, which comes back as NaN (an error).
#include <cstdint>
#include <memory>
#include <string>

#include "drivers/hokuyo/urg_emulator.hpp"
#include "hal/range_scanner.hpp"
#include "hal/sim/laser_model.hpp"

namespace nearfar::sim {

class WireLaser {
 public:
  // Makes the pty and a link to it in a fresh directory under $TMPDIR (removed again by the
  // destructor). Throws std::runtime_error if the pty or the directory cannot be made, and
  // std::invalid_argument if the laser's steps are not within the URG-04LX's 44..725.
  explicit WireLaser(const LaserParams& laser);
  ~WireLaser();
  WireLaser(const WireLaser&) = delete;
  WireLaser& operator=(const WireLaser&) = delete;

  // The stable device path the driver opens (a symlink to the current pty slave).
  const std::string& device_path() const { return link_; }

  // The revolution the laser model just completed; the emulator sends it at its next scan.
  // A `drop`ped scan goes out with a bad block checksum: on the wire, a lost scan is a garbled
  // one, which the driver must reject.
  void offer(const hal::RangeScan& scan, bool garble);
  // Once per physics step: applies the fault state's edges, then lets the emulator answer
  // requests and send the scans that are due at t_ns.
  void step(std::int64_t t_ns, bool disconnected, bool frozen);

  const drivers::urg::UrgEmulator& emulator() const { return *emu_; }

 private:
  void fill(std::int64_t t_ns, std::span<std::uint16_t> ranges_mm) const;

  LaserParams params_;
  std::string dir_, link_;
  hal::RangeScan latest_{};
  bool have_scan_ = false, unplugged_ = false;
  std::unique_ptr<drivers::urg::UrgEmulator> emu_;
};

}  // namespace nearfar::sim
