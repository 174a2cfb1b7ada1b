#pragma once
// A classic CAN 2.0 frame as the drivers pass it around: the same fields as Linux's struct
// can_frame, without depending on <linux/can.h>, so that the codecs, the in-process bus and the
// emulators build and test anywhere. socketcan.cpp converts at the socket boundary.
#include <array>
#include <cstdint>

namespace nearfar::drivers::can {

struct Frame {
  std::uint32_t id = 0;  // 11-bit (or 29-bit when extended) identifier, no flag bits
  bool extended = false;
  bool rtr = false;
  bool error = false;    // a controller error frame (id = CAN_ERR_* class bits, data = details)
  std::uint8_t len = 0;  // 0..8
  std::array<std::uint8_t, 8> data{};
  std::int64_t stamp_ns = 0;  // receive time on the caller's clock (0 for frames to send)
};

inline bool operator==(const Frame& a, const Frame& b) {
  return a.id == b.id && a.extended == b.extended && a.rtr == b.rtr && a.error == b.error &&
         a.len == b.len && a.data == b.data;
}

// Error-frame class bits in Frame::id (the values of <linux/can/error.h>, so that a SocketCAN
// error frame passes through unchanged).
constexpr std::uint32_t kErrTxTimeout = 0x001, kErrLostArb = 0x002, kErrCrtl = 0x004,
                        kErrProt = 0x008, kErrTrx = 0x010, kErrAck = 0x020, kErrBusOff = 0x040,
                        kErrBusError = 0x080, kErrRestarted = 0x100;
// data[1] of a kErrCrtl frame.
constexpr std::uint8_t kCrtlRxOverflow = 0x01, kCrtlTxOverflow = 0x02, kCrtlRxWarning = 0x04,
                       kCrtlTxWarning = 0x08, kCrtlRxPassive = 0x10, kCrtlTxPassive = 0x20,
                       kCrtlActive = 0x40;

}  // namespace nearfar::drivers::can
