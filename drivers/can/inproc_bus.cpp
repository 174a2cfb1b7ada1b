#include "drivers/can/inproc_bus.hpp"

#include <stdexcept>

namespace nearfar::drivers::can {

InprocBus::Endpoint::Endpoint(InprocBus& bus, std::size_t capacity) : bus_(bus), queue_(capacity) {
  if (capacity == 0) throw std::invalid_argument("InprocBus::attach: rx_capacity must be > 0");
}

bool InprocBus::Endpoint::push(const Frame& f) {
  if (size_ == queue_.size()) {
    ++stats_.dropped_rx;
    return false;
  }
  queue_[(head_ + size_) % queue_.size()] = f;
  ++size_;
  return true;
}

SendResult InprocBus::Endpoint::send(const Frame& frame) {
  const std::lock_guard lock(bus_.mu_);
  if (bus_.bus_off_) {
    ++stats_.dropped_tx;
    return SendResult::bus_down;
  }
  ++stats_.sent;
  ++bus_.frames_;
  Frame f = frame;
  f.error = false;  // only the controller makes error frames
  bus_.deliver(this, f);
  return SendResult::sent;
}

bool InprocBus::Endpoint::receive(Frame& out) {
  const std::lock_guard lock(bus_.mu_);
  if (size_ == 0) return false;
  out = queue_[head_];
  head_ = (head_ + 1) % queue_.size();
  --size_;
  ++stats_.received;
  if (out.error) ++stats_.error_frames;
  return true;
}

TransportStats InprocBus::Endpoint::stats() const {
  const std::lock_guard lock(bus_.mu_);
  return stats_;
}

std::size_t InprocBus::Endpoint::pending() const {
  const std::lock_guard lock(bus_.mu_);
  return size_;
}

InprocBus::Endpoint& InprocBus::attach(std::size_t rx_capacity) {
  const std::lock_guard lock(mu_);
  endpoints_.push_back(std::unique_ptr<Endpoint>(new Endpoint(*this, rx_capacity)));
  return *endpoints_.back();
}

void InprocBus::deliver(const Endpoint* from, const Frame& f) {
  Frame stamped = f;
  if (stamp_) stamped.stamp_ns = stamp_();
  for (auto& e : endpoints_)
    if (e.get() != from) e->push(stamped);
}

void InprocBus::bus_off() {
  const std::lock_guard lock(mu_);
  if (bus_off_) return;
  bus_off_ = true;
  Frame err;
  err.error = true;
  err.id = kErrBusOff;
  err.len = 8;
  deliver(nullptr, err);
}

void InprocBus::restart() {
  const std::lock_guard lock(mu_);
  if (!bus_off_) return;
  bus_off_ = false;
  Frame err;
  err.error = true;
  err.id = kErrRestarted;
  err.len = 8;
  deliver(nullptr, err);
}

bool InprocBus::is_bus_off() const {
  const std::lock_guard lock(mu_);
  return bus_off_;
}

std::uint64_t InprocBus::frames_on_bus() const {
  const std::lock_guard lock(mu_);
  return frames_;
}

}  // namespace nearfar::drivers::can
