#include "firmware/shell/shell_server.hpp"

#include <fcntl.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

#include "firmware/rt/threads.hpp"
#include "hal/clock.hpp"

namespace nearfar::firmware::shell {
namespace {

constexpr std::size_t kMaxPending = 64 * 1024;
constexpr std::size_t kMaxClients = 4;

std::runtime_error failure(const std::string& what) {
  return std::runtime_error(what + ": " + std::strerror(errno));
}

}  // namespace

ShellServer::ShellServer(Shell& shell, const ShellEndpoints& endpoints)
    : shell_(shell), ep_(endpoints) {
  if (ep_.pty) {
    pty_master_ = ::posix_openpt(O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (pty_master_ < 0 || ::grantpt(pty_master_) != 0 || ::unlockpt(pty_master_) != 0)
      throw failure("shell pty");
    pty_path_ = ::ptsname(pty_master_);
    // Holding the slave open keeps the master readable while no terminal is attached, and
    // making it raw here means the kernel never echoes or edits: the shell does both.
    pty_slave_ = ::open(pty_path_.c_str(), O_RDWR | O_NOCTTY | O_CLOEXEC);
    termios t{};
    if (pty_slave_ < 0 || ::tcgetattr(pty_slave_, &t) != 0) throw failure("shell pty " + pty_path_);
    ::cfmakeraw(&t);
    ::tcsetattr(pty_slave_, TCSANOW, &t);
    pty_session_ = std::make_unique<Session>("pty:" + pty_path_);
    pty_pending_ = shell_.open(*pty_session_);
  }
  if (!ep_.serial.empty()) {
    drivers::SerialConfig sc;
    sc.path = ep_.serial;
    sc.baud = ep_.serial_baud;
    sc.max_backoff_ns = 1'000'000'000;
    serial_ = std::make_unique<drivers::SerialPort>(sc);
    serial_->open(hal::wall_ns());  // absent now: maintain() retries
  }
  if (!ep_.socket_path.empty()) {
    sockaddr_un addr{};
    if (ep_.socket_path.size() >= sizeof addr.sun_path)
      throw std::runtime_error("shell socket " + ep_.socket_path + ": path too long");
    addr.sun_family = AF_UNIX;
    std::memcpy(addr.sun_path, ep_.socket_path.c_str(), ep_.socket_path.size() + 1);
    listen_fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (listen_fd_ < 0) throw failure("shell socket " + ep_.socket_path);
    ::unlink(ep_.socket_path.c_str());  // a stale socket from a previous run
    if (::bind(listen_fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0 ||
        ::chmod(ep_.socket_path.c_str(), 0660) != 0 || ::listen(listen_fd_, 4) != 0)
      throw failure("shell socket " + ep_.socket_path);
  }
}

ShellServer::~ShellServer() {
  stop();
  for (Client& c : clients_) ::close(c.fd);
  if (listen_fd_ >= 0) {
    ::close(listen_fd_);
    ::unlink(ep_.socket_path.c_str());
  }
  if (pty_slave_ >= 0) ::close(pty_slave_);
  if (pty_master_ >= 0) ::close(pty_master_);
}

void ShellServer::start() {
  running_ = true;
  thread_ = std::thread([this] {
    rt::apply_thread_spec("shell");
    run();
  });
}

void ShellServer::stop() {
  running_ = false;
  if (thread_.joinable()) thread_.join();
}

bool ShellServer::flush(int fd, std::string& pending) {
  while (!pending.empty()) {
    const ssize_t n = ::write(fd, pending.data(), pending.size());
    if (n > 0) {
      pending.erase(0, static_cast<std::size_t>(n));
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    return n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK);  // false: the peer is gone
  }
  return true;
}

void ShellServer::serve_pty() {
  char buf[4096];
  const ssize_t n = ::read(pty_master_, buf, sizeof buf);
  if (n > 0) pty_pending_ += shell_.receive(*pty_session_, std::string_view(buf, n));
  if (pty_session_->closed) {  // exit on a pty: a fresh session, as a terminal would show
    pty_session_ = std::make_unique<Session>("pty:" + pty_path_);
    pty_pending_ += shell_.open(*pty_session_);
  }
  flush(pty_master_, pty_pending_);
  if (pty_pending_.size() > kMaxPending) pty_pending_.clear();  // nobody is reading
}

void ShellServer::serve_serial(std::int64_t now_ns) {
  const bool was_open = serial_->state() == drivers::PortState::open;
  if (!serial_->maintain(now_ns)) {
    serial_session_.reset();
    return;
  }
  std::string out;
  if (!was_open || !serial_session_) {
    serial_session_ = std::make_unique<Session>("serial:" + ep_.serial);
    out = shell_.open(*serial_session_);
  }
  std::uint8_t buf[1024];
  const drivers::IoResult r = serial_->read(buf, 0);
  if (r.bytes > 0)
    out += shell_.receive(*serial_session_,
                          std::string_view(reinterpret_cast<const char*>(buf), r.bytes));
  if (serial_session_->closed) {  // a UART cannot hang up: lock and start over
    serial_session_ = std::make_unique<Session>("serial:" + ep_.serial);
    out += shell_.open(*serial_session_);
  }
  if (!out.empty())
    serial_->write({reinterpret_cast<const std::uint8_t*>(out.data()), out.size()}, 20);
}

void ShellServer::accept_clients() {
  for (;;) {
    const int fd = ::accept4(listen_fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) return;
    if (clients_.size() >= kMaxClients) {
      const char busy[] = "nearfar shell: too many sessions\n";
      [[maybe_unused]] const ssize_t w = ::write(fd, busy, sizeof busy - 1);
      ::close(fd);
      continue;
    }
    ucred cred{};
    socklen_t len = sizeof cred;
    std::string origin = "unix";
    if (::getsockopt(fd, SOL_SOCKET, SO_PEERCRED, &cred, &len) == 0)
      origin += ":uid=" + std::to_string(cred.uid) + " pid=" + std::to_string(cred.pid);
    Client c;
    c.fd = fd;
    c.session = std::make_unique<Session>(origin);
    c.pending = shell_.open(*c.session);
    clients_.push_back(std::move(c));
  }
}

void ShellServer::serve_client(Client& c) {
  char buf[4096];
  const ssize_t n = ::read(c.fd, buf, sizeof buf);
  if (n == 0 || (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)) {
    c.session->closed = true;
    return;
  }
  if (n > 0) c.pending += shell_.receive(*c.session, std::string_view(buf, n));
  if (!flush(c.fd, c.pending) || c.pending.size() > kMaxPending) c.session->closed = true;
}

void ShellServer::run() {
  while (running_.load()) {
    std::vector<pollfd> fds;
    if (pty_master_ >= 0) fds.push_back({pty_master_, POLLIN, 0});
    if (listen_fd_ >= 0) fds.push_back({listen_fd_, POLLIN, 0});
    for (const Client& c : clients_) fds.push_back({c.fd, POLLIN, 0});
    // Serial ports are polled by reading with no wait, so the whole pass sleeps in poll().
    ::poll(fds.data(), fds.size(), 20);
    if (pty_master_ >= 0) serve_pty();
    if (serial_) serve_serial(hal::wall_ns());
    if (listen_fd_ >= 0) accept_clients();
    for (Client& c : clients_) serve_client(c);
    for (std::size_t i = 0; i < clients_.size();) {
      if (clients_[i].session->closed) {
        flush(clients_[i].fd, clients_[i].pending);
        ::close(clients_[i].fd);
        clients_.erase(clients_.begin() + static_cast<std::ptrdiff_t>(i));
      } else {
        ++i;
      }
    }
  }
}

}  // namespace nearfar::firmware::shell
