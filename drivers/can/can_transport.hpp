#pragma once
// What a CAN protocol stack (the CiA 402 master, the drive emulator) needs from a bus: send a
// frame, take the next received one, never block. Implemented over a real SocketCAN raw socket
// (socketcan.hpp) and over the in-process bus (inproc_bus.hpp), so that the same master runs on
// the robot, in the QEMU guest on vcan0, and in host tests and the simulator.
#include <cstdint>

#include "drivers/can/can_frame.hpp"

namespace nearfar::drivers::can {

enum class SendResult : std::uint8_t {
  sent,
  queue_full,  // ENOBUFS / EAGAIN: the frame was dropped and counted; not fatal
  bus_down,    // the interface is down or gone (ENETDOWN, ENODEV); the owner reopens
};

struct TransportStats {
  std::uint64_t sent = 0, received = 0, dropped_tx = 0, dropped_rx = 0, error_frames = 0;
};

class Transport {
 public:
  virtual ~Transport() = default;
  // No heap allocation, no blocking.
  virtual SendResult send(const Frame& frame) = 0;
  // The next received frame (error frames included, Frame::error set); false when none waits.
  // No heap allocation, no blocking.
  virtual bool receive(Frame& out) = 0;
  virtual TransportStats stats() const = 0;
};

}  // namespace nearfar::drivers::can
