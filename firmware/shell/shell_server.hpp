#pragma once
// Where the shell is served: a serial device (the robot's console UART or a USB gadget tty,
// reopened when it goes away), a pty (tests, and a local `picocom $(path)`), and a Unix stream
// socket (`socat - UNIX-CONNECT:/run/nearfar/shell.sock`, at most 4 sessions). One thread (the
// "shell" row of the thread table, SCHED_OTHER) serves them all with non-blocking I/O; output
// to a client that does not read is bounded (the session is dropped beyond 64 kB queued).
#include <atomic>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "drivers/serial/serial_port.hpp"
#include "firmware/shell/shell.hpp"

namespace nearfar::firmware::shell {

struct ShellEndpoints {
  bool pty = false;
  std::string serial;  // "" = none
  int serial_baud = 115200;
  std::string socket_path;  // "" = none
};

class ShellServer {
 public:
  // Opens every endpoint; throws std::runtime_error naming the one that cannot be opened (a
  // serial device that is merely absent is not an error: it is retried every second).
  ShellServer(Shell& shell, const ShellEndpoints& endpoints);
  ~ShellServer();
  ShellServer(const ShellServer&) = delete;
  ShellServer& operator=(const ShellServer&) = delete;

  const std::string& pty_path() const { return pty_path_; }
  void start();
  void stop();

 private:
  struct Client {
    int fd = -1;
    std::unique_ptr<Session> session;
    std::string pending;  // output the client has not taken yet
  };
  void run();
  void serve_pty();
  void serve_serial(std::int64_t now_ns);
  void accept_clients();
  void serve_client(Client& c);
  static bool flush(int fd, std::string& pending);

  Shell& shell_;
  ShellEndpoints ep_;
  int pty_master_ = -1, pty_slave_ = -1, listen_fd_ = -1;
  std::string pty_path_;
  std::unique_ptr<Session> pty_session_, serial_session_;
  std::string pty_pending_;
  std::unique_ptr<drivers::SerialPort> serial_;
  std::vector<Client> clients_;
  std::atomic<bool> running_{false};
  std::thread thread_;
};

}  // namespace nearfar::firmware::shell
