#pragma once
// The service manager's side channel (sd_notify(3)) without libsystemd: one AF_UNIX datagram
// per message to the socket systemd names in NOTIFY_SOCKET, each datagram a few newline-separated
// VAR=value assignments ("READY=1", "WATCHDOG=1", "STATUS=...", "STOPPING=1").
//
// NOTIFY_SOCKET is an absolute path ("/run/systemd/notify") or, with a leading '@', a name in
// the Linux abstract namespace (the '@' stands for the leading NUL byte of sun_path, and the
// address length is exact: no trailing NUL, since every byte of an abstract name counts).
// Other forms (relative paths, systemd 254's "vsock:" addresses, names too long for sun_path)
// are a configuration error: enabled() stays true, so the error is not mistaken for "not
// under systemd", and every send returns false with error() saying NOTIFY_SOCKET and why.
//
// Real-time use: the supervisor (a SCHED_FIFO thread) calls watchdog(). After construction
// ready(), watchdog(), stopping() and send() make one non-blocking sendto(MSG_DONTWAIT |
// MSG_NOSIGNAL) on a socket created at construction: they never block (a service manager
// that does not read makes them fail with EAGAIN instead) and do no heap allocation; status()
// formats into a fixed stack buffer and does no heap allocation either. A failure only records
// errno; error() composes the text later, off the real-time path.
//
// The send functions may be called from several threads at once (sendto is thread-safe and the
// failure record is atomic); error() then tells of whichever send finished last.
#include <atomic>
#include <cstdint>
#include <string>
#include <string_view>

namespace nearfar::firmware::service {

class ServiceNotifier {
 public:
  // From NOTIFY_SOCKET, WATCHDOG_USEC and WATCHDOG_PID (read now, with getenv; the environment
  // is not modified, so children inherit NOTIFY_SOCKET: run the unit with NotifyAccess=main so
  // that nothing but this process can pet the watchdog). Without NOTIFY_SOCKET the notifier is
  // disabled. WATCHDOG_USEC that is not a positive decimal, or a WATCHDOG_PID that is not ours
  // (or not a number), gives watchdog_usec() == 0, as sd_watchdog_enabled(3) does.
  static ServiceNotifier from_environment();

  // Disabled: enabled() false, every send a no-op that returns true.
  ServiceNotifier() = default;
  // Explicit (tests, or a composition root that read its own configuration): socket_path as
  // NOTIFY_SOCKET would hold it (an empty path is a bad address, not "disabled"); watchdog_usec
  // the watchdog timeout in microseconds, 0 (or negative) = none.
  ServiceNotifier(std::string socket_path, std::int64_t watchdog_usec);
  ~ServiceNotifier();

  // Move-only: the socket has one owner. A moved-from notifier is disabled.
  ServiceNotifier(ServiceNotifier&& other) noexcept;
  ServiceNotifier& operator=(ServiceNotifier&& other) noexcept;
  ServiceNotifier(const ServiceNotifier&) = delete;
  ServiceNotifier& operator=(const ServiceNotifier&) = delete;

  // True under systemd (NOTIFY_SOCKET was set), even if the address turned out to be unusable.
  bool enabled() const { return enabled_; }
  // The watchdog timeout systemd expects pings within, in microseconds; 0 when it asked for
  // none, when it asked another process (WATCHDOG_PID), or when the notifier is disabled.
  // Ping every watchdog_usec()/2 (see watchdog_feeder.hpp).
  std::int64_t watchdog_usec() const { return watchdog_usec_; }
  const std::string& socket_path() const { return path_; }

  // No heap allocation; never blocks.
  bool ready() { return send("READY=1"); }
  // After stopping(), watchdog() sends nothing (false; true if disabled): STOPPING=1 is the last,
  // even when the supervisor thread pets while another thread stops (seen once in CI: a WATCHDOG=1
  // sent a moment after STOPPING=1). stopping() waits, spinning, for a pet already under way to
  // finish (one sendto); watchdog() never waits.
  bool watchdog();
  bool stopping();
  // "STATUS=text" with every control byte (newlines above all: they would start a new
  // assignment) replaced by a space, and text cut to 200 bytes at a UTF-8 character boundary
  // (systemctl status shows one line). No heap allocation; never blocks.
  bool status(std::string_view text);
  // One datagram, sent as given (one or more "VAR=value" lines). True if the manager's socket
  // took it, or if disabled. No heap allocation; never blocks.
  bool send(std::string_view message);

  // Why the last send failed, e.g. "NOTIFY_SOCKET=/run/x.sock: sendto: Resource temporarily
  // unavailable"; "" if it succeeded (or nothing was sent). Allocates: not for real-time threads.
  std::string error() const;

  static constexpr std::size_t kMaxStatusBytes = 200;

 private:
  void close_socket() noexcept;

  bool enabled_ = false;
  std::int64_t watchdog_usec_ = 0;
  std::string path_;
  std::string config_error_;  // set at construction if the address cannot be used; then fd_ < 0
  int fd_ = -1;
  // sockaddr_un, kept as bytes so that this header does not pull in <sys/un.h>.
  alignas(8) unsigned char addr_[112] = {};
  unsigned addr_len_ = 0;
  // The last send's failure: which call and its errno (0 = it succeeded).
  std::atomic<const char*> last_op_{nullptr};
  std::atomic<int> last_errno_{0};
  // Dekker-style hand-off between watchdog() and stopping(), sequentially consistent: a pet
  // either counts itself in before stopping_ is set (and stopping() waits for it) or sees it.
  std::atomic<bool> stopping_{false};
  std::atomic<int> pets_in_flight_{0};
};

}  // namespace nearfar::firmware::service
