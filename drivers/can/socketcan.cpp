#include "drivers/can/socketcan.hpp"

#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <stdexcept>

namespace nearfar::drivers::can {
namespace {

static_assert(kErrTxTimeout == CAN_ERR_TX_TIMEOUT && kErrCrtl == CAN_ERR_CRTL &&
                  kErrProt == CAN_ERR_PROT && kErrBusOff == CAN_ERR_BUSOFF &&
                  kErrBusError == CAN_ERR_BUSERROR && kErrRestarted == CAN_ERR_RESTARTED,
              "can_frame.hpp error classes must be the kernel's, so error frames pass unchanged");

constexpr auto kRelaxed = std::memory_order_relaxed;

// The errors that mean the interface is down or gone, not that one frame failed.
bool link_gone(int err) {
  return err == ENETDOWN || err == ENODEV || err == ENXIO;
}

std::int64_t monotonic_ns() {
  timespec ts{};
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

}  // namespace

Frame from_can_frame(const ::can_frame& cf, std::int64_t stamp_ns) {
  Frame f;
  f.error = (cf.can_id & CAN_ERR_FLAG) != 0;
  f.extended = !f.error && (cf.can_id & CAN_EFF_FLAG) != 0;
  f.rtr = !f.error && (cf.can_id & CAN_RTR_FLAG) != 0;
  f.id = f.error      ? cf.can_id & CAN_ERR_MASK
         : f.extended ? cf.can_id & CAN_EFF_MASK
                      : cf.can_id & CAN_SFF_MASK;
  f.len = std::min<std::uint8_t>(cf.len, CAN_MAX_DLEN);
  // An RTR frame carries no data on the wire; its len is the requested length.
  if (!f.rtr) std::memcpy(f.data.data(), cf.data, f.len);
  f.stamp_ns = stamp_ns;
  return f;
}

bool to_can_frame(const Frame& f, ::can_frame& out) {
  if (f.len > CAN_MAX_DLEN || (f.rtr && f.error)) return false;
  const std::uint32_t limit = (f.extended || f.error) ? CAN_EFF_MASK : CAN_SFF_MASK;
  if (f.id > limit) return false;
  ::can_frame cf{};
  cf.can_id = f.id;
  if (f.error) {
    cf.can_id |= CAN_ERR_FLAG;
  } else {
    if (f.extended) cf.can_id |= CAN_EFF_FLAG;
    if (f.rtr) cf.can_id |= CAN_RTR_FLAG;
  }
  cf.len = f.len;
  if (!f.rtr) std::memcpy(cf.data, f.data.data(), f.len);
  out = cf;
  return true;
}

SocketCan::SocketCan(ClockFn clock, int rcvbuf_bytes)
    : clock_(std::move(clock)), rcvbuf_wanted_(rcvbuf_bytes) {
  if (rcvbuf_bytes <= 0)
    throw std::invalid_argument("SocketCan: rcvbuf_bytes must be > 0 (got " +
                                std::to_string(rcvbuf_bytes) + ")");
}

SocketCan::~SocketCan() {
  close();
}

void SocketCan::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  rcvbuf_granted_ = 0;
}

std::int64_t SocketCan::now() const {
  return clock_ ? clock_() : monotonic_ns();
}

void SocketCan::note_errno(int err) {
  last_errno_.store(err, kRelaxed);
  if (link_gone(err)) link_down_ = true;
}

bool SocketCan::open(const std::string& ifname, std::string* why) {
  close();
  link_down_ = false;
  ovfl_seen_ = 0;
  ifname_ = ifname;
  auto fail = [&](const std::string& what, int err) {
    last_errno_.store(err, kRelaxed);
    close();
    if (why) {
      *why = "socketcan " + ifname + ": " + what;
      if (err != 0) *why += std::string(": ") + std::strerror(err);
    }
    return false;
  };
  if (ifname.empty() || ifname.size() >= IFNAMSIZ)
    return fail("the interface name must be 1.." + std::to_string(IFNAMSIZ - 1) + " characters", 0);

  fd_ = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
  if (fd_ < 0)
    return fail("socket(PF_CAN, SOCK_RAW, CAN_RAW) failed (no AF_CAN in the kernel?)", errno);

  ifreq ifr{};
  std::memcpy(ifr.ifr_name, ifname.c_str(), ifname.size() + 1);
  if (::ioctl(fd_, SIOCGIFINDEX, &ifr) != 0) return fail("no such interface (SIOCGIFINDEX)", errno);
  const int index = ifr.ifr_ifindex;
  if (::ioctl(fd_, SIOCGIFFLAGS, &ifr) != 0) return fail("cannot read the link flags", errno);
  if (!(ifr.ifr_flags & IFF_UP))
    return fail("the interface is down (ip link set " + ifname + " up, or CanLink::start)", 0);

  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = index;
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0)
    return fail("bind", errno);

  const can_err_mask_t errs = kSubscribedErrors;
  if (::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &errs, sizeof errs) != 0)
    return fail("CAN_RAW_ERR_FILTER", errno);
  const int on = 1;
  if (::setsockopt(fd_, SOL_SOCKET, SO_RXQ_OVFL, &on, sizeof on) != 0)
    return fail("SO_RXQ_OVFL", errno);
  // FORCE bypasses rmem_max but needs CAP_NET_ADMIN; without it the capped size still helps.
  if (::setsockopt(fd_, SOL_SOCKET, SO_RCVBUFFORCE, &rcvbuf_wanted_, sizeof rcvbuf_wanted_) != 0 &&
      ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &rcvbuf_wanted_, sizeof rcvbuf_wanted_) != 0)
    return fail("SO_RCVBUF " + std::to_string(rcvbuf_wanted_), errno);
  socklen_t sz = sizeof rcvbuf_granted_;
  if (::getsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &rcvbuf_granted_, &sz) != 0) rcvbuf_granted_ = 0;
  return true;
}

SendResult SocketCan::send(const Frame& frame) {
  ::can_frame cf;
  if (frame.error || !to_can_frame(frame, cf)) {
    rejected_tx_.fetch_add(1, kRelaxed);
    dropped_tx_.fetch_add(1, kRelaxed);
    return SendResult::queue_full;
  }
  if (fd_ < 0) {
    dropped_tx_.fetch_add(1, kRelaxed);
    return SendResult::bus_down;
  }
  for (;;) {
    const ssize_t n = ::send(fd_, &cf, sizeof cf, MSG_DONTWAIT);
    if (n == static_cast<ssize_t>(sizeof cf)) {
      sent_.fetch_add(1, kRelaxed);
      return SendResult::sent;
    }
    const int err = n < 0 ? errno : EIO;  // a partial CAN datagram cannot happen; treat as failure
    if (err == EINTR) {
      interrupted_.fetch_add(1, kRelaxed);
      continue;
    }
    dropped_tx_.fetch_add(1, kRelaxed);
    last_errno_.store(err, kRelaxed);
    if (err == ENOBUFS || err == EAGAIN || err == EWOULDBLOCK) return SendResult::queue_full;
    // Anything else is not a full queue; the owner's reopen says what is wrong.
    link_down_ = true;
    return SendResult::bus_down;
  }
}

bool SocketCan::receive(Frame& out) {
  if (fd_ < 0) return false;
  for (;;) {
    ::can_frame cf;
    iovec iov{&cf, sizeof cf};
    alignas(cmsghdr) char control[CMSG_SPACE(sizeof(std::uint32_t))];
    msghdr msg{};
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control;
    msg.msg_controllen = sizeof control;
    const ssize_t n = ::recvmsg(fd_, &msg, MSG_DONTWAIT);
    if (n < 0) {
      const int err = errno;
      if (err == EINTR) {
        interrupted_.fetch_add(1, kRelaxed);
        continue;
      }
      if (err != EAGAIN && err != EWOULDBLOCK) note_errno(err);
      return false;
    }
    for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c; c = CMSG_NXTHDR(&msg, c)) {
      if (c->cmsg_level != SOL_SOCKET || c->cmsg_type != SO_RXQ_OVFL) continue;
      std::uint32_t total;
      std::memcpy(&total, CMSG_DATA(c), sizeof total);
      // The kernel's count is per socket and wraps at 2^32; unsigned subtraction handles it.
      dropped_rx_.fetch_add(total - ovfl_seen_, kRelaxed);
      ovfl_seen_ = total;
    }
    if (n != static_cast<ssize_t>(sizeof cf) || (msg.msg_flags & MSG_TRUNC)) {
      odd_reads_.fetch_add(1, kRelaxed);  // e.g. a CAN FD frame; we never enabled them
      continue;
    }
    out = from_can_frame(cf, now());
    received_.fetch_add(1, kRelaxed);
    if (out.error) error_frames_.fetch_add(1, kRelaxed);
    return true;
  }
}

bool SocketCan::wait(int timeout_ms) {
  if (fd_ < 0) return false;
  const std::int64_t deadline = monotonic_ns() + std::int64_t{timeout_ms} * 1'000'000;
  int left = timeout_ms;
  for (;;) {
    pollfd p{fd_, POLLIN, 0};
    const int n = ::poll(&p, 1, left);
    if (n > 0) return true;  // POLLIN, or POLLERR / POLLNVAL for receive() to report
    if (n == 0) return false;
    if (errno != EINTR) {
      last_errno_.store(errno, kRelaxed);
      return false;
    }
    interrupted_.fetch_add(1, kRelaxed);
    if (timeout_ms >= 0) {
      const std::int64_t rest_ns = deadline - monotonic_ns();
      if (rest_ns <= 0) return false;
      left = static_cast<int>((rest_ns + 999'999) / 1'000'000);
    }
  }
}

TransportStats SocketCan::stats() const {
  TransportStats s;
  s.sent = sent_.load(kRelaxed);
  s.received = received_.load(kRelaxed);
  s.dropped_tx = dropped_tx_.load(kRelaxed);
  s.dropped_rx = dropped_rx_.load(kRelaxed);
  s.error_frames = error_frames_.load(kRelaxed);
  return s;
}

SocketCanCounters SocketCan::counters() const {
  SocketCanCounters c;
  c.rejected_tx = rejected_tx_.load(kRelaxed);
  c.interrupted = interrupted_.load(kRelaxed);
  c.odd_reads = odd_reads_.load(kRelaxed);
  c.last_errno = last_errno_.load(kRelaxed);
  return c;
}

}  // namespace nearfar::drivers::can
