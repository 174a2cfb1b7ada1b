// The diagnostics shell over a pty against the firmware on the simulated robot, and the systemd
// watchdog path against a fake NOTIFY_SOCKET.
#include <crypt.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>

#include <cmath>
#include <regex>

#include "tests/hil/firmware_process.hpp"
#include "tests/hil/nearfard_runner.hpp"

namespace nearfar_hil {
namespace {

constexpr const char* kPassword = "hil-password";

fs::path shell_config(const fs::path& dir, const std::string& hash) {
  const fs::path p = sanitiser_config(dir);
  std::string cfg = slurp(p);
  const std::string empty = "password_hash: \"\"";
  cfg.replace(cfg.find(empty), empty.size(), "password_hash: \"" + hash + "\"");
  std::ofstream(p) << cfg;
  return p;
}

// The config's hash, made with crypt(3) as `nearfar-tool hash-password` would.
std::string hash_of(const std::string& password) {
  crypt_data data{};
  const char* h = crypt_r(password.c_str(), "$6$rounds=5000$hilsalt$", &data);
  return h ? h : "";
}

double number_after(const std::string& text, const std::string& key) {
  const auto at = text.rfind(key);
  return at == std::string::npos ? NAN : std::atof(text.c_str() + at + key.size());
}

// The measured speed in a status reply ("measured +0.48 m/s").
double measured(const std::string& status) {
  return number_after(status, "measured ");
}

// `status` until `done` holds for its reply (the loop publishes once per frame, and in lockstep
// under the sanitisers a frame takes a while), or `timeout_s`; the last reply.
template <class F>
std::string status_until(FirmwareProcess& fw, F done, double timeout_s) {
  const double end = wall_s() + timeout_s;
  std::string st;
  do {
    st = fw.command("status");
    if (done(st)) break;
    usleep(100000);
  } while (wall_s() < end);
  return st;
}

// Reads from `fd` until `text` arrives or `timeout_s` passes.
std::string read_until(int fd, const std::string& text, double timeout_s) {
  std::string got;
  const double end = wall_s() + timeout_s;
  char buf[4096];
  while (got.find(text) == std::string::npos && wall_s() < end) {
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, 50) > 0) {
      const ssize_t n = read(fd, buf, sizeof buf);
      if (n <= 0) break;
      got.append(buf, n);
    }
  }
  return got;
}

TEST(ShellHil, AnswersGuardsJogsAndStopsOnEstop) {
  const fs::path dir = temp_dir("shell");
  const std::string hash = hash_of(kPassword);
  ASSERT_EQ(hash.rfind("$6$", 0), 0u) << "could not make a crypt(3) hash: " << hash;
  // The "serial device" is the far end of a pty pair this test holds, as a USB-serial cable's
  // tty would be; the Unix socket is the local endpoint.
  const int uart = posix_openpt(O_RDWR | O_NOCTTY | O_CLOEXEC);
  ASSERT_GE(uart, 0);
  ASSERT_EQ(grantpt(uart), 0);
  ASSERT_EQ(unlockpt(uart), 0);
  const std::string uart_path = ptsname(uart);
  const fs::path sock_path = dir / "shell.sock";
  FirmwareProcess fw({"--shell-pty", "--shell-serial", uart_path, "--shell-socket",
                      sock_path.string(), "--config", shell_config(dir, hash).string(),
                      "--max-time", "900", "--out", (dir / "out").string()});
  ASSERT_TRUE(fw.open_shell(60)) << fw.output();
  {
    // The serial console: the firmware opens it raw and greets the terminal.
    EXPECT_NE(read_until(uart, "nearfar> ", 30).find("diagnostics shell"), std::string::npos);
    ASSERT_EQ(write(uart, "version\r", 8), 8);
    EXPECT_NE(read_until(uart, "(C++20", 30).find("nearfard"), std::string::npos);
    // The Unix socket: a local session with its own origin.
    const int c = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::snprintf(a.sun_path, sizeof a.sun_path, "%s", sock_path.c_str());
    ASSERT_EQ(connect(c, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    EXPECT_NE(read_until(c, "nearfar> ", 30).find("diagnostics shell"), std::string::npos);
    ASSERT_EQ(write(c, "version\n", 8), 8);
    EXPECT_NE(read_until(c, "(C++20", 30).find("nearfard"), std::string::npos);
    close(c);
  }
  fw.send("\r");
  fw.read_shell("", "nearfar> ", 30);
  // The loop publishes from its first frame on.
  std::string st = status_until(
      fw, [](const std::string& r) { return r.find("autonomy:") != std::string::npos; }, 120);
  EXPECT_NE(st.find("autonomy: autonomous"), std::string::npos) << st;
  EXPECT_NE(st.find("camera"), std::string::npos) << st;
  EXPECT_NE(st.find("faults: none"), std::string::npos) << st;
  const std::string top = fw.command("top");
  EXPECT_NE(top.find("nf-control"), std::string::npos) << top;
  EXPECT_NE(top.find("TOTAL"), std::string::npos) << top;
  const std::string sensors = fw.command("sensors");
  EXPECT_NE(sensors.find("fps"), std::string::npos) << sensors;
  EXPECT_NE(sensors.find("laser:"), std::string::npos) << sensors;
  const std::string map = fw.command("map");
  EXPECT_NE(map.find('R'), std::string::npos) << map;
  EXPECT_NE(fw.command("farod").find("FAR-OD"), std::string::npos);

  // Actuation: locked, then refused while autonomy drives, then forced.
  EXPECT_NE(fw.command("drive 0.5 0").find("needs `unlock`"), std::string::npos);
  EXPECT_NE(fw.command("unlock", "password: ").find("password: "), std::string::npos);
  EXPECT_NE(fw.command("wrong-password", "nearfar> ", 60, false).find("wrong password"),
            std::string::npos);
  fw.command("unlock", "password: ");
  const std::string unlocked = fw.command(kPassword, "nearfar> ", 60, false);
  EXPECT_NE(unlocked.find("unlocked"), std::string::npos) << unlocked;
  EXPECT_EQ(unlocked.find(kPassword), std::string::npos) << "the password was echoed";
  EXPECT_NE(fw.command("drive 0.5 0").find("autonomy has the drives"), std::string::npos);
  EXPECT_NE(fw.command("drive 0.5 0 4 force").find("jogging"), std::string::npos);
  st = status_until(
      fw,
      [](const std::string& r) {
        return r.find("autonomy: jog") != std::string::npos && measured(r) > 0.4;
      },
      240);
  EXPECT_GT(measured(st), 0.4) << st;  // the wheels turn at the jog's 0.5 m/s

  // estop: the loop's stop goes out within one loop cycle, and the robot comes to rest.
  EXPECT_NE(fw.command("estop").find("ESTOP"), std::string::npos);
  st = status_until(
      fw, [](const std::string& r) { return r.find("autonomy: ESTOP") != std::string::npos; }, 120);
  EXPECT_NE(st.find("autonomy: ESTOP"), std::string::npos) << st;
  EXPECT_NE(st.find("quick-stopped"), std::string::npos) << st;
  const double cycles = number_after(st, "ms after the request (");
  EXPECT_LE(cycles, 1.0) << st;
  st = status_until(
      fw, [](const std::string& r) { return std::abs(measured(r)) <= 0.02; }, 120);
  EXPECT_LE(std::abs(measured(st)), 0.02) << st;

  // Bad lines are refused without harm: still estopped, still answering.
  EXPECT_NE(fw.command(std::string(10000, 'x'), "nearfar> ", 60, false)
                .find("line longer than 256 bytes"),
            std::string::npos);
  // Binary: bytes a serial line delivers when the baud rate is wrong or a device babbles (NUL,
  // 8-bit, stray controls; the editing keys are the line editor's tests).
  std::string garbage;
  for (int i = 0; i < 2048; ++i) {
    const int b = (i * 37 + 11) % 256;
    garbage += static_cast<char>(b >= 0x20 && b < 0x80 ? b : b < 0x20 ? 0 : b);
  }
  fw.send(garbage + "\r");
  EXPECT_NE(fw.read_shell("error: line", "nearfar> ", 60).find("non-text byte"), std::string::npos);
  st = fw.command("status");
  EXPECT_NE(st.find("autonomy: ESTOP"), std::string::npos) << st;
  EXPECT_NE(fw.command("drive 0.5 0").find("in estop"), std::string::npos);

  // Cleared, the robot holds; now autonomy does not have the drives and a plain jog goes.
  EXPECT_NE(fw.command("estop clear").find("holding"), std::string::npos);
  st = status_until(
      fw, [](const std::string& r) { return r.find("autonomy: hold") != std::string::npos; }, 120);
  EXPECT_NE(st.find("drives enabled"), std::string::npos) << st;
  EXPECT_NE(fw.command("drive 0.5 0 2").find("jogging"), std::string::npos);
  st = status_until(
      fw, [](const std::string& r) { return measured(r) > 0.4; }, 240);
  EXPECT_GT(measured(st), 0.4) << st;
  EXPECT_NE(fw.command("estop").find("ESTOP"), std::string::npos);
  st = status_until(
      fw, [](const std::string& r) { return r.find("autonomy: ESTOP") != std::string::npos; }, 120);

  // The audit trail names the session.
  const std::string log = fw.command("log tail 50");
  EXPECT_NE(log.find("shell pty:"), std::string::npos) << log;
  EXPECT_NE(log.find("drive 0.5 0 force: accepted"), std::string::npos) << log;

  // reboot: allowed (autonomy does not drive in estop); the firmware exits for systemd to restart.
  fw.send("reboot\r");
  EXPECT_EQ(fw.wait_exit(120), 3) << fw.output();
  EXPECT_NE(fw.output().find("reboot requested"), std::string::npos) << fw.output();
  EXPECT_FALSE(fs::exists(sock_path)) << "the socket outlived the firmware";
  close(uart);
}

// A datagram socket standing in for systemd's NOTIFY_SOCKET: every message with its arrival time.
class FakeNotifySocket {
 public:
  explicit FakeNotifySocket(const fs::path& path) : path_(path) {
    fd_ = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::snprintf(a.sun_path, sizeof a.sun_path, "%s", path.c_str());
    bound_ = bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
  }
  ~FakeNotifySocket() { close(fd_); }
  bool bound() const { return bound_; }
  void drain() {
    char buf[512];
    for (ssize_t n; (n = recv(fd_, buf, sizeof buf, 0)) > 0;)
      messages.emplace_back(wall_s(), std::string(buf, n));
  }
  std::vector<std::pair<double, std::string>> messages;

 private:
  fs::path path_;
  int fd_ = -1;
  bool bound_ = false;
};

TEST(ServiceHil, WatchdogIsFedOnlyWhileTheLoopTicks) {
  const fs::path dir = temp_dir("watchdog");
  FakeNotifySocket sock(dir / "notify.sock");
  ASSERT_TRUE(sock.bound());
  // WATCHDOG_USEC 400 ms: the supervisor pets every 200 ms. The loop freezes at 6 s for 5 s.
  FirmwareProcess fw(
      {"--realtime", "--serve", "--stall", "6+5", "--config", sanitiser_config(dir).string()},
      {{"NOTIFY_SOCKET", (dir / "notify.sock").string()}, {"WATCHDOG_USEC", "400000"}},
      "WATCHDOG_PID");
  // Watch until the freeze is over and feeding has resumed (a loaded machine runs the sanitised
  // build's frames late, and so the freeze), or 180 s.
  auto resumed = [&] {
    double last = -1, gap_end = -1;
    int after = 0;
    for (const auto& [t, m] : sock.messages) {
      if (m != "WATCHDOG=1") continue;
      if (last >= 0 && t - last >= 4.0) gap_end = t, after = 0;
      if (gap_end >= 0 && t > gap_end) ++after;
      last = t;
    }
    return after >= 5;
  };
  const double t0 = wall_s();
  while (wall_s() - t0 < 180 && fw.alive() && !resumed()) {
    sock.drain();
    usleep(10000);
  }
  fw.signal(SIGTERM);
  EXPECT_EQ(fw.wait_exit(60), 0) << fw.output();
  sock.drain();
  ASSERT_FALSE(sock.messages.empty()) << fw.output();
  EXPECT_EQ(sock.messages.back().second, "STOPPING=1");
  std::vector<double> feeds;
  double ready = -1;
  for (const auto& [t, m] : sock.messages) {
    if (m == "READY=1" && ready < 0) ready = t;
    if (m == "WATCHDOG=1") feeds.push_back(t);
  }
  ASSERT_GE(ready, 0) << "no READY=1";
  ASSERT_FALSE(feeds.empty());
  EXPECT_LE(ready, feeds.front()) << "WATCHDOG=1 before READY=1";
  ASSERT_GE(feeds.size(), 10u) << fw.output();
  // The longest silence is the frozen loop (the injected 5 s, less the supervisor's timeout),
  // and it is followed by feeding again once the loop ticks.
  double gap = 0, gap_end = 0;
  for (std::size_t i = 1; i < feeds.size(); ++i)
    if (feeds[i] - feeds[i - 1] > gap) {
      gap = feeds[i] - feeds[i - 1];
      gap_end = feeds[i];
    }
  EXPECT_GE(gap, 4.0);
  EXPECT_LT(gap_end, feeds.back() + 1e-9);
  EXPECT_GE(std::count_if(feeds.begin(), feeds.end(), [&](double t) { return t > gap_end; }), 5)
      << "feeding did not resume";
  EXPECT_NE(fw.output().find("supervisor stopped the drives"), std::string::npos) << fw.output();
}

}  // namespace
}  // namespace nearfar_hil
