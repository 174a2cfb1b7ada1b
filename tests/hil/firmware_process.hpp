#pragma once
// nearfard as a child process that a HIL test talks to while it runs: its stdout read line by
// line, its diagnostics shell on the pty it prints, signals, the exit code.
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <string>
#include <utility>
#include <vector>

namespace nearfar_hil {

inline double wall_s() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + ts.tv_nsec * 1e-9;
}

class FirmwareProcess {
 public:
  // Starts NEARFARD_PATH with `args`; `env` adds NAME=VALUE pairs; `pid_env`: a variable set to
  // the child's own pid (WATCHDOG_PID, as systemd sets it).
  FirmwareProcess(const std::vector<std::string>& args,
                  const std::vector<std::pair<std::string, std::string>>& env = {},
                  const std::string& pid_env = "") {
    int out[2];
    if (pipe2(out, O_CLOEXEC) != 0) return;
    pid_ = fork();
    if (pid_ == 0) {
      dup2(out[1], 1);
      dup2(out[1], 2);
      for (const auto& [k, v] : env) setenv(k.c_str(), v.c_str(), 1);
      if (!pid_env.empty()) setenv(pid_env.c_str(), std::to_string(getpid()).c_str(), 1);
      std::vector<char*> argv;
      argv.push_back(const_cast<char*>(NEARFARD_PATH));
      for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      execv(NEARFARD_PATH, argv.data());
      _exit(127);
    }
    close(out[1]);
    out_ = out[0];
    fcntl(out_, F_SETFL, O_NONBLOCK);
  }
  ~FirmwareProcess() {
    if (pid_ > 0 && !exited_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    if (out_ >= 0) close(out_);
    if (pty_ >= 0) close(pty_);
  }

  // Everything the process printed so far (reads what is pending).
  const std::string& output() {
    char buf[4096];
    for (ssize_t n; (n = read(out_, buf, sizeof buf)) > 0;) output_.append(buf, n);
    return output_;
  }
  // Waits until the output contains `text`; false after `timeout_s`.
  bool wait_output(const std::string& text, double timeout_s) {
    const double end = wall_s() + timeout_s;
    while (output().find(text) == std::string::npos) {
      if (wall_s() > end || !alive()) return output().find(text) != std::string::npos;
      pollfd p{out_, POLLIN, 0};
      poll(&p, 1, 50);
    }
    return true;
  }
  bool alive() {
    if (exited_) return false;
    int st = 0;
    if (waitpid(pid_, &st, WNOHANG) == pid_) {
      exited_ = true;
      exit_code_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
    }
    return !exited_;
  }
  // Waits for the exit; the exit code, or -1 on timeout.
  int wait_exit(double timeout_s) {
    const double end = wall_s() + timeout_s;
    while (alive() && wall_s() < end) {
      output();
      usleep(20000);
    }
    output();
    return exited_ ? exit_code_ : -1;
  }
  void signal(int sig) { kill(pid_, sig); }

  // The shell: opens the pty the firmware printed ("shell pty: PATH").
  bool open_shell(double timeout_s) {
    if (!wait_output("shell pty: ", timeout_s)) return false;
    const std::size_t at = output_.find("shell pty: ") + 11;
    const std::string path = output_.substr(at, output_.find('\n', at) - at);
    pty_ = open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (pty_ < 0) return false;
    termios t{};
    tcgetattr(pty_, &t);
    cfmakeraw(&t);
    tcsetattr(pty_, TCSANOW, &t);
    return true;
  }
  // Sends raw bytes to the shell.
  void send(const std::string& bytes) {
    std::size_t done = 0;
    while (done < bytes.size()) {
      const ssize_t n = write(pty_, bytes.data() + done, bytes.size() - done);
      if (n > 0)
        done += static_cast<std::size_t>(n);
      else
        usleep(1000);
    }
  }
  // Reads the shell's output until `until` appears after `after` (or timeout); returns what
  // came.
  std::string read_shell(const std::string& after, const std::string& until, double timeout_s) {
    std::string got;
    const double end = wall_s() + timeout_s;
    char buf[4096];
    auto done = [&] {
      const std::size_t a = got.find(after);
      return a != std::string::npos && got.find(until, a + after.size()) != std::string::npos;
    };
    while (!done() && wall_s() < end) {
      pollfd p{pty_, POLLIN, 0};
      poll(&p, 1, 50);
      for (ssize_t n; (n = read(pty_, buf, sizeof buf)) > 0;) got.append(buf, n);
    }
    return got;
  }
  // A command line and its reply. The shell echoes the line, then prints the reply above a fresh
  // prompt (erasing the prompt line with ESC [ K first), so the reply is complete when a prompt
  // follows the ESC [ K that follows this line's echo. Anchoring on the echo skips a late reply
  // to an earlier line (a blank line's prompt, say) that was still in flight when this line was
  // sent, which would otherwise end this read early and shift every later reply by one; only
  // what follows the echo is returned. A line that is not echoed as typed (a password, a line
  // the editor refuses) passes echoed = false and anchors on the ESC [ K alone.
  std::string command(const std::string& line, const std::string& prompt = "nearfar> ",
                      double timeout_s = 60, bool echoed = true) {
    send(line + "\r");
    const std::string anchor = echoed ? line : std::string();
    std::string got;
    const double end = wall_s() + timeout_s;
    char buf[4096];
    std::size_t from = std::string::npos;
    auto done = [&] {
      const std::size_t a = got.find(anchor);
      if (a == std::string::npos) return false;
      const std::size_t k = got.find("\x1b[K", a + anchor.size());
      if (k == std::string::npos) return false;
      from = a;
      return got.find(prompt, k + 3) != std::string::npos;
    };
    while (!done() && wall_s() < end) {
      pollfd p{pty_, POLLIN, 0};
      poll(&p, 1, 50);
      for (ssize_t n; (n = read(pty_, buf, sizeof buf)) > 0;) got.append(buf, n);
    }
    return from == std::string::npos ? got : got.substr(from);
  }

 private:
  pid_t pid_ = -1;
  int out_ = -1, pty_ = -1;
  bool exited_ = false;
  int exit_code_ = -1;
  std::string output_;
};

}  // namespace nearfar_hil
