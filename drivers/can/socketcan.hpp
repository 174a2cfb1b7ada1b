#pragma once
// The CAN transport on a Linux SocketCAN raw socket (can0 on the robot, vcan0 in the QEMU guest).
//
// Choices, and why:
// - One non-blocking CAN_RAW socket per user. The kernel's default CAN_RAW_LOOPBACK = 1 and
//   CAN_RAW_RECV_OWN_MSGS = 0 are kept, so two sockets on one interface see each other's frames
//   but not their own: the same contract as InprocBus, which tests and the simulator use.
// - Error frames are subscribed (CAN_RAW_ERR_FILTER) for the classes a master must act on:
//   bus-off, controller problems (warning/passive/overflow), restarted, tx timeout, protocol
//   violations and bus errors. They arrive through receive() with Frame::error set.
// - The receive buffer is enlarged (SO_RCVBUFFORCE when privileged, else SO_RCVBUF, which the
//   kernel caps at net.core.rmem_max): a CAN frame costs ~1 KiB of skb truesize, so the default
//   ~200 KiB holds only ~200 frames, one bus burst behind a stalled thread. Overflow drops are
//   read from the kernel's SO_RXQ_OVFL counter into TransportStats::dropped_rx.
// - Frames are stamped with an injected clock (default CLOCK_MONOTONIC) when receive() takes
//   them, not with kernel timestamps, so that the simulator and the QEMU runs share one
//   notion of time with the rest of the firmware.
// - open() fails on an interface that is down: opening would succeed, but every send would
//   then fail with ENETDOWN and the owner's reopen loop would spin instead of backing off.
// - send() refuses, and counts, frames this layer cannot put on the wire (len > 8, an id out of
//   range, Frame::error set: only a controller makes error frames, as in InprocBus). They are
//   reported as queue_full ("dropped, counted, not fatal"), the closest SendResult.
//
// open/close/send/receive/wait belong to one thread (the device I/O thread); stats() and
// counters() may be read from any thread.
#include <linux/can.h>

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>

#include "drivers/can/can_transport.hpp"

namespace nearfar::drivers::can {

// struct can_frame -> Frame, stamped with stamp_ns. A len above 8 (not a classic frame) is
// clamped to 8.
Frame from_can_frame(const ::can_frame& cf, std::int64_t stamp_ns);
// Frame -> struct can_frame. False (out untouched) when the frame has len > 8, an id wider than
// 11 bits (standard) or 29 bits (extended, error), or both rtr and error set.
bool to_can_frame(const Frame& f, ::can_frame& out);

// The error classes open() subscribes to (kErr* bits of can_frame.hpp).
constexpr std::uint32_t kSubscribedErrors =
    kErrBusOff | kErrCrtl | kErrRestarted | kErrTxTimeout | kErrProt | kErrBusError;

// What SocketCan counts beyond TransportStats.
struct SocketCanCounters {
  std::uint64_t rejected_tx = 0;  // frames send() refused (see to_can_frame); in dropped_tx too
  std::uint64_t interrupted = 0;  // EINTR restarts
  std::uint64_t odd_reads = 0;    // datagrams that were not one struct can_frame (skipped)
  int last_errno = 0;             // of the last failed system call
};

class SocketCan final : public Transport {
 public:
  using ClockFn = std::function<std::int64_t()>;
  static constexpr int kDefaultRcvbufBytes = 1 << 20;

  // clock stamps received frames (empty: CLOCK_MONOTONIC). rcvbuf_bytes is the receive buffer
  // to ask for. Throws std::invalid_argument when rcvbuf_bytes <= 0.
  explicit SocketCan(ClockFn clock = {}, int rcvbuf_bytes = kDefaultRcvbufBytes);
  ~SocketCan() override;
  SocketCan(const SocketCan&) = delete;
  SocketCan& operator=(const SocketCan&) = delete;

  // Opens a raw socket bound to ifname (closing any previous one). False, with `why` naming the
  // interface, the step and the errno text, when the kernel has no AF_CAN, the interface does
  // not exist or is down, or a setting is refused. Allocates (call at start-up or on reconnect).
  bool open(const std::string& ifname, std::string* why = nullptr);
  void close();

  // queue_full on ENOBUFS / EAGAIN (the device queue is full: dropped, counted, not fatal);
  // bus_down on ENETDOWN / ENODEV / ENXIO, on any other failure, and when not open.
  // No heap allocation, no blocking.
  SendResult send(const Frame& frame) override;
  // No heap allocation, no blocking. A link-gone errno (ENETDOWN, ENODEV, ENXIO) sets
  // link_down(); the frames already queued stay readable until then.
  bool receive(Frame& out) override;
  TransportStats stats() const override;

  // Blocks until a frame (or a socket error, which receive() then reports) is waiting, or
  // timeout_ms passes (negative: no limit). True when receive() should be called. Restarts on
  // EINTR with the time left. False at once when not open. No heap allocation.
  bool wait(int timeout_ms);

  int fd() const { return fd_; }
  bool is_open() const { return fd_ >= 0; }
  // The interface went down or away under an open socket (send or receive said so); the owner
  // should close and reopen. Cleared by open().
  bool link_down() const { return link_down_; }
  const std::string& interface_name() const { return ifname_; }
  // The receive buffer the kernel granted (0 when not open).
  int rcvbuf_bytes() const { return rcvbuf_granted_; }
  SocketCanCounters counters() const;

 private:
  std::int64_t now() const;
  void note_errno(int err);

  ClockFn clock_;
  int rcvbuf_wanted_;
  int fd_ = -1;
  int rcvbuf_granted_ = 0;
  bool link_down_ = false;
  std::string ifname_;
  std::uint32_t ovfl_seen_ = 0;  // the kernel's SO_RXQ_OVFL count at the last frame
  std::atomic<std::uint64_t> sent_{0}, received_{0}, dropped_tx_{0}, dropped_rx_{0},
      error_frames_{0}, rejected_tx_{0}, interrupted_{0}, odd_reads_{0};
  std::atomic<int> last_errno_{0};
};

}  // namespace nearfar::drivers::can
