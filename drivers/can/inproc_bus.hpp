#pragma once
// An in-process CAN bus: every frame an endpoint sends is delivered to every other endpoint, in
// send order, as on a real bus (a sender does not receive its own frames, like SocketCAN's
// default CAN_RAW_RECV_OWN_MSGS = 0). Host tests and the simulator attach the CiA 402 master and
// the drive emulators to it; the QEMU harness swaps it for vcan0.
//
// Each endpoint has a bounded receive queue (sized at attach, like a socket's receive buffer);
// a frame that does not fit is dropped and counted as dropped_rx. Thread-safe with one short
// mutex-protected copy per frame, for tests and the simulator that pump endpoints from different
// threads; the robot's real-time path talks to SocketCAN, never to this.
//
// Faults for tests: bus_off() makes sends fail (bus_down) and delivers a kErrBusOff error frame
// to every endpoint; restart() delivers kErrRestarted and lets traffic flow again. A clock
// function, when set, stamps delivered frames.
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <vector>

#include "drivers/can/can_transport.hpp"

namespace nearfar::drivers::can {

class InprocBus {
 public:
  class Endpoint final : public Transport {
   public:
    SendResult send(const Frame& frame) override;
    bool receive(Frame& out) override;
    TransportStats stats() const override;
    std::size_t pending() const;  // frames waiting to be received

   private:
    friend class InprocBus;
    Endpoint(InprocBus& bus, std::size_t capacity);
    bool push(const Frame& f);  // bus_.mu_ held

    InprocBus& bus_;
    std::vector<Frame> queue_;  // ring
    std::size_t head_ = 0, size_ = 0;
    TransportStats stats_;
  };

  using StampFn = std::function<std::int64_t()>;
  explicit InprocBus(StampFn stamp = {}) : stamp_(std::move(stamp)) {}
  InprocBus(const InprocBus&) = delete;
  InprocBus& operator=(const InprocBus&) = delete;

  // Endpoints live as long as the bus. Allocates (call at start-up).
  Endpoint& attach(std::size_t rx_capacity = 256);

  void bus_off();
  void restart();
  bool is_bus_off() const;
  std::uint64_t frames_on_bus() const;

 private:
  void deliver(const Endpoint* from, const Frame& f);  // mu_ held

  StampFn stamp_;
  mutable std::mutex mu_;
  std::vector<std::unique_ptr<Endpoint>> endpoints_;
  bool bus_off_ = false;
  std::uint64_t frames_ = 0;
};

}  // namespace nearfar::drivers::can
