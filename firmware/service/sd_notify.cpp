#include "firmware/service/sd_notify.hpp"

#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <thread>
#include <utility>

namespace nearfar::firmware::service {

namespace {

// A positive decimal that fits, or 0: systemd writes WATCHDOG_USEC and WATCHDOG_PID as plain
// decimals, so anything else means the variable is not systemd's and must not be trusted.
std::int64_t parse_positive(const char* s) {
  if (s == nullptr || *s == '\0') return 0;
  std::int64_t v = 0;
  for (const char* p = s; *p != '\0'; ++p) {
    if (*p < '0' || *p > '9') return 0;
    const int d = *p - '0';
    if (v > (std::numeric_limits<std::int64_t>::max() - d) / 10) return 0;
    v = v * 10 + d;
  }
  return v;
}

// errno == -1 marks "the address could not be used" (the text is config_error_).
constexpr int kConfigError = -1;

}  // namespace

ServiceNotifier ServiceNotifier::from_environment() {
  const char* socket = std::getenv("NOTIFY_SOCKET");
  if (socket == nullptr) return ServiceNotifier();
  std::int64_t usec = parse_positive(std::getenv("WATCHDOG_USEC"));
  // WATCHDOG_PID absent = the watchdog is ours (older systemd does not set it); present, it must
  // name this process, since a child that inherited the environment must not feed its parent's.
  if (const char* pid = std::getenv("WATCHDOG_PID"); pid != nullptr) {
    if (parse_positive(pid) != static_cast<std::int64_t>(::getpid())) usec = 0;
  }
  return ServiceNotifier(socket, usec);
}

ServiceNotifier::ServiceNotifier(std::string socket_path, std::int64_t watchdog_usec)
    : enabled_(true),
      watchdog_usec_(watchdog_usec > 0 ? watchdog_usec : 0),
      path_(std::move(socket_path)) {
  const std::string where = "NOTIFY_SOCKET=\"" + path_ + "\": ";
  static_assert(sizeof(sockaddr_un) <= sizeof(addr_), "addr_ holds a sockaddr_un");
  sockaddr_un sa{};
  sa.sun_family = AF_UNIX;
  constexpr std::size_t kPathMax = sizeof(sa.sun_path);
  if (path_.empty()) {
    config_error_ = where + "empty address (expected an absolute path or @abstract name)";
  } else if (path_[0] == '@') {
    // Abstract: NUL + name, with no terminator; the length passed to sendto says where it ends.
    const std::size_t n = path_.size() - 1;
    if (n == 0) {
      config_error_ = where + "empty abstract socket name";
    } else if (n > kPathMax - 1) {
      config_error_ = where + "abstract name of " + std::to_string(n) +
                      " bytes is too long for sun_path (at most " + std::to_string(kPathMax - 1) +
                      ")";
    } else {
      sa.sun_path[0] = '\0';
      std::memcpy(sa.sun_path + 1, path_.data() + 1, n);
      addr_len_ = static_cast<unsigned>(offsetof(sockaddr_un, sun_path) + 1 + n);
    }
  } else if (path_[0] != '/') {
    config_error_ = where + "not an absolute path or @abstract name (relative paths and " +
                    "vsock addresses are not supported)";
  } else if (path_.size() >= kPathMax) {
    config_error_ = where + "path of " + std::to_string(path_.size()) +
                    " bytes is too long for sun_path (at most " + std::to_string(kPathMax - 1) +
                    ")";
  } else if (path_.find('\0') != std::string::npos) {
    config_error_ = where + "path contains a NUL byte";
  } else {
    std::memcpy(sa.sun_path, path_.data(), path_.size());
    addr_len_ = static_cast<unsigned>(offsetof(sockaddr_un, sun_path) + path_.size() + 1);
  }
  if (config_error_.empty()) {
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (fd_ < 0) config_error_ = where + "socket: " + std::strerror(errno);
  }
  if (!config_error_.empty()) {
    addr_len_ = 0;
    return;
  }
  std::memcpy(addr_, &sa, sizeof(sa));
}

ServiceNotifier::~ServiceNotifier() {
  close_socket();
}

void ServiceNotifier::close_socket() noexcept {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

ServiceNotifier::ServiceNotifier(ServiceNotifier&& other) noexcept {
  *this = std::move(other);
}

ServiceNotifier& ServiceNotifier::operator=(ServiceNotifier&& other) noexcept {
  if (this == &other) return *this;
  close_socket();
  enabled_ = std::exchange(other.enabled_, false);
  watchdog_usec_ = std::exchange(other.watchdog_usec_, 0);
  path_ = std::move(other.path_);
  other.path_.clear();
  config_error_ = std::move(other.config_error_);
  other.config_error_.clear();
  fd_ = std::exchange(other.fd_, -1);
  std::memcpy(addr_, other.addr_, sizeof(addr_));
  addr_len_ = std::exchange(other.addr_len_, 0u);
  last_op_.store(other.last_op_.exchange(nullptr));
  last_errno_.store(other.last_errno_.exchange(0));
  stopping_.store(other.stopping_.exchange(false));
  return *this;
}

bool ServiceNotifier::watchdog() {
  pets_in_flight_.fetch_add(1);
  const bool ok = stopping_.load() ? !enabled_ : send("WATCHDOG=1");
  pets_in_flight_.fetch_sub(1);
  return ok;
}

bool ServiceNotifier::stopping() {
  stopping_.store(true);
  while (pets_in_flight_.load() != 0) std::this_thread::yield();
  return send("STOPPING=1");
}

bool ServiceNotifier::send(std::string_view message) {
  if (!enabled_) return true;
  if (fd_ < 0) {
    last_op_.store(nullptr, std::memory_order_relaxed);
    last_errno_.store(kConfigError, std::memory_order_release);
    return false;
  }
  ssize_t n;
  do {
    n = ::sendto(fd_, message.data(), message.size(), MSG_DONTWAIT | MSG_NOSIGNAL,
                 reinterpret_cast<const sockaddr*>(addr_), static_cast<socklen_t>(addr_len_));
  } while (n < 0 && errno == EINTR);
  if (n == static_cast<ssize_t>(message.size())) {
    last_errno_.store(0, std::memory_order_release);
    return true;
  }
  last_op_.store("sendto", std::memory_order_relaxed);
  // A short datagram cannot happen on AF_UNIX; should it, it is a failure all the same.
  last_errno_.store(n < 0 ? errno : EMSGSIZE, std::memory_order_release);
  return false;
}

bool ServiceNotifier::status(std::string_view text) {
  constexpr std::string_view kKey = "STATUS=";
  char buf[kKey.size() + kMaxStatusBytes];
  std::size_t n = text.size();
  if (n > kMaxStatusBytes) {
    n = kMaxStatusBytes;
    // Back up to the first byte of a UTF-8 character (continuation bytes are 10xxxxxx).
    while (n > 0 && (static_cast<unsigned char>(text[n]) & 0xC0) == 0x80) --n;
  }
  std::memcpy(buf, kKey.data(), kKey.size());
  for (std::size_t i = 0; i < n; ++i) {
    const auto c = static_cast<unsigned char>(text[i]);
    buf[kKey.size() + i] = (c < 0x20 || c == 0x7F) ? ' ' : static_cast<char>(c);
  }
  return send(std::string_view(buf, kKey.size() + n));
}

std::string ServiceNotifier::error() const {
  const int err = last_errno_.load(std::memory_order_acquire);
  if (err == 0) return {};
  if (err == kConfigError) return config_error_;
  const char* op = last_op_.load(std::memory_order_relaxed);
  return "NOTIFY_SOCKET=\"" + path_ + "\": " + (op ? op : "send") + ": " + std::strerror(err);
}

}  // namespace nearfar::firmware::service
