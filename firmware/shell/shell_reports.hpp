#pragma once
// The text of the shell's read-only reports, from the loop's OperatorView.
#include <string>

#include "firmware/operator_link.hpp"

namespace nearfar::firmware::shell {

struct StatusContext {
  std::string version, hal, recording;
};

// status: mode, autonomy, loop health, pose and goal, every device's health, faults.
std::string status_text(const OperatorView& v, const StatusContext& c);
// top's second half: the loop's per-stage latency histogram and deadline misses.
std::string latency_text(const OperatorView& v);
// sensors: camera rate and pair skew, laser rate and errors, drive/CAN state, and the drivers'
// own counters when the backend has them (--hal mixed/linux: SCIP and CANopen counters).
std::string sensors_text(const OperatorView& v, const std::string& driver_counters);
// farod: FAR-OD's frames and rate, error rate, training ring fill, the far map's age, and what
// the latest-frame handoff overwrote; "not running" in the FAST-OD-only modes.
std::string farod_text(const OperatorView& v);

}  // namespace nearfar::firmware::shell
