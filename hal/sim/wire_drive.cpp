#include "hal/sim/wire_drive.hpp"

#include <stdexcept>
#include <string>

namespace nearfar::sim {
namespace {

drivers::can::DriveEmulatorConfig emulator_config(int node_id) {
  if (node_id < 1 || node_id > 127)
    throw std::invalid_argument("drive node id " + std::to_string(node_id) + ": must be in 1..127");
  drivers::can::DriveEmulatorConfig c;
  c.node_id = static_cast<std::uint8_t>(node_id);
  return c;
}

}  // namespace

WireDrive::WireDrive(const WireDriveParams& params)
    : params_(params),
      bus_([this] { return t_ns_; }),
      left_(bus_.attach(), emulator_config(params.left_node_id)),
      right_(bus_.attach(), emulator_config(params.right_node_id)) {
  if (params.left_node_id == params.right_node_id)
    throw std::invalid_argument("drive node ids: left and right must differ");
  if (!(params.counts_per_m > 0)) throw std::invalid_argument("drive counts_per_m: must be > 0");
}

void WireDrive::step(std::int64_t t_ns, bool fault, bool disconnected) {
  t_ns_ = t_ns;
  if (fault && !faulted_) left_.inject_fault(0x2310);  // over-current
  if (!fault && faulted_) left_.clear_fault_cause();
  faulted_ = fault;
  if (disconnected != silenced_) left_.go_silent(disconnected);
  silenced_ = disconnected;
  left_.step(t_ns);
  right_.step(t_ns);
}

double WireDrive::left_mps() const {
  return left_.velocity_actual() / params_.counts_per_m;
}

double WireDrive::right_mps() const {
  const double v = right_.velocity_actual() / params_.counts_per_m;
  return params_.right_inverted ? -v : v;
}

}  // namespace nearfar::sim
