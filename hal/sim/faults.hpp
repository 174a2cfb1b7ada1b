#pragma once
// Which faults each simulated device can suffer, and the command-line form of a fault
// (`--fault camera:freeze@10+2`). The schedule itself lives in World::faults (world files may
// list faults too); the simulator applies it at run time.
//
//   camera: drop, freeze, noise, disconnect     laser: drop, freeze, noise, disconnect
//   drive:  fault, disconnect                   pose:  freeze, noise, disconnect
//   bumper: freeze, disconnect
//
// drop: each frame/scan is lost with `probability`; freeze: the last output repeats;
// noise: the device's normal noise times `magnitude`; disconnect: the device stops answering;
// fault: the drive reports a fault and stops.
#include <string>
#include <string_view>

#include "hal/sim/world.hpp"

namespace nearfar::sim {

bool fault_device_valid(std::string_view device);
bool fault_kind_valid(std::string_view device, std::string_view kind);
// "camera, laser, drive, pose, bumper": for error messages.
std::string fault_devices();
// "drop, freeze, noise, disconnect" for "camera"; "" for an unknown device.
std::string fault_kinds(std::string_view device);

// Parses DEVICE:KIND@START[+DURATION][,p=PROB][,x=MAGNITUDE] (times in seconds of simulated
// time), e.g. "camera:freeze@10+2", "laser:drop@0,p=0.3", "drive:fault@20". Throws
// std::invalid_argument naming the argument and what is wrong. origin is "--fault".
FaultSpec parse_fault_arg(std::string_view arg);

}  // namespace nearfar::sim
