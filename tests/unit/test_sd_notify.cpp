// ServiceNotifier against a fake service manager: an AF_UNIX datagram socket bound under a temp
// directory or in the abstract namespace, read with recv, as systemd reads NOTIFY_SOCKET.
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <sys/un.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "firmware/service/sd_notify.hpp"

using nearfar::firmware::service::ServiceNotifier;

#include "alloc_probe.hpp"

namespace {

// The manager's end. Receives with a 5 s timeout so that a missing datagram fails the test
// instead of hanging it (the timeout is a guard, never what a test measures).
class FakeManager {
 public:
  // abstract: bind "@nearfar-test-<pid>-<n>"; otherwise a socket file in a fresh temp dir.
  explicit FakeManager(bool abstract) { open(abstract, ""); }
  // A socket file at `path` (in a directory another FakeManager owns); removed at destruction.
  explicit FakeManager(const std::string& path) : file_(path) { open(false, path); }
  ~FakeManager() {
    ::close(fd_);
    if (!file_.empty()) ::unlink(file_.c_str());
    if (!dir_.empty()) ::rmdir(dir_.c_str());
  }
  const std::string& address() const { return address_; }
  std::optional<std::string> receive() {
    char buf[4096];
    const ssize_t n = ::recv(fd_, buf, sizeof(buf), 0);
    if (n < 0) return std::nullopt;
    return std::string(buf, static_cast<std::size_t>(n));
  }
  // True if nothing is waiting (so a test can show a send produced no datagram).
  bool empty() {
    char c;
    return ::recv(fd_, &c, 1, MSG_DONTWAIT | MSG_PEEK) < 0 && errno == EAGAIN;
  }

 private:
  void open(bool abstract, const std::string& path) {
    static int counter = 0;
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    EXPECT_GE(fd_, 0) << std::strerror(errno);
    sockaddr_un sa{};
    sa.sun_family = AF_UNIX;
    socklen_t len;
    if (abstract) {
      const std::string name =
          "nearfar-test-" + std::to_string(::getpid()) + "-" + std::to_string(++counter);
      address_ = "@" + name;
      std::memcpy(sa.sun_path + 1, name.data(), name.size());
      len = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + 1 + name.size());
    } else {
      if (path.empty()) {
        char tmpl[] = "/tmp/nearfar-sdnotify-XXXXXX";
        EXPECT_NE(::mkdtemp(tmpl), nullptr) << std::strerror(errno);
        dir_ = tmpl;
        file_ = dir_ + "/notify";
      }
      address_ = file_;
      std::memcpy(sa.sun_path, address_.data(), address_.size());
      len = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + address_.size() + 1);
    }
    EXPECT_EQ(::bind(fd_, reinterpret_cast<sockaddr*>(&sa), len), 0) << std::strerror(errno);
    timeval tv{5, 0};
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));
  }

  int fd_ = -1;
  std::string file_, dir_, address_;
};

// Sets/unsets the sd_notify variables for one test and restores them after.
class EnvGuard {
 public:
  EnvGuard() {
    for (const char* k : kVars) {
      const char* v = std::getenv(k);
      saved_.push_back(v ? std::optional<std::string>(v) : std::nullopt);
      ::unsetenv(k);
    }
  }
  ~EnvGuard() {
    for (std::size_t i = 0; i < saved_.size(); ++i) {
      if (saved_[i])
        ::setenv(kVars[i], saved_[i]->c_str(), 1);
      else
        ::unsetenv(kVars[i]);
    }
  }
  void set(const char* k, const std::string& v) { ::setenv(k, v.c_str(), 1); }

 private:
  static constexpr const char* kVars[] = {"NOTIFY_SOCKET", "WATCHDOG_USEC", "WATCHDOG_PID"};
  std::vector<std::optional<std::string>> saved_;
};

void expect_exact_messages(FakeManager& m) {
  ServiceNotifier n(m.address(), 0);
  ASSERT_TRUE(n.enabled());
  EXPECT_TRUE(n.ready()) << n.error();
  EXPECT_TRUE(n.watchdog()) << n.error();
  EXPECT_TRUE(n.status("scanning, 3 obstacles")) << n.error();
  EXPECT_TRUE(n.stopping()) << n.error();
  EXPECT_EQ(n.error(), "");
  EXPECT_EQ(m.receive(), "READY=1");
  EXPECT_EQ(m.receive(), "WATCHDOG=1");
  EXPECT_EQ(m.receive(), "STATUS=scanning, 3 obstacles");
  EXPECT_EQ(m.receive(), "STOPPING=1");
  EXPECT_TRUE(m.empty());
}

}  // namespace

TEST(ServiceNotifier, PathSocketReceivesExactlyTheMessages) {
  FakeManager m(false);
  expect_exact_messages(m);
}

// The address length must be exact: a trailing NUL would name another abstract socket, and
// the datagrams would not arrive (ECONNREFUSED).
TEST(ServiceNotifier, AbstractSocketReceivesExactlyTheMessages) {
  FakeManager m(true);
  ASSERT_EQ(m.address()[0], '@');
  expect_exact_messages(m);
}

TEST(ServiceNotifier, SendPassesAssignmentLinesThrough) {
  FakeManager m(false);
  ServiceNotifier n(m.address(), 0);
  EXPECT_TRUE(n.send("STATUS=up\nMAINPID=42"));
  EXPECT_EQ(m.receive(), "STATUS=up\nMAINPID=42");
}

TEST(ServiceNotifier, StatusIsOneLineAndBounded) {
  FakeManager m(false);
  ServiceNotifier n(m.address(), 0);
  EXPECT_TRUE(n.status("line one\nREADY=1\r\tend"));
  EXPECT_EQ(m.receive(), "STATUS=line one READY=1  end");  // no second assignment smuggled in

  EXPECT_TRUE(n.status(std::string(500, 'x')));
  EXPECT_EQ(m.receive(), "STATUS=" + std::string(ServiceNotifier::kMaxStatusBytes, 'x'));

  // A two-byte character straddling the bound is left out whole, not cut in half.
  const std::string straddling =
      std::string(ServiceNotifier::kMaxStatusBytes - 1, 'y') + "\xC3\xA9";
  EXPECT_TRUE(n.status(straddling));
  EXPECT_EQ(m.receive(), "STATUS=" + std::string(ServiceNotifier::kMaxStatusBytes - 1, 'y'));
}

TEST(ServiceNotifier, WithoutNotifySocketEverySendIsANoOp) {
  EnvGuard env;
  env.set("WATCHDOG_USEC", "1000000");  // no NOTIFY_SOCKET: not under systemd after all
  ServiceNotifier n = ServiceNotifier::from_environment();
  EXPECT_FALSE(n.enabled());
  EXPECT_EQ(n.watchdog_usec(), 0);
  EXPECT_TRUE(n.ready());
  EXPECT_TRUE(n.watchdog());
  EXPECT_TRUE(n.status("x"));
  EXPECT_TRUE(n.stopping());
  EXPECT_EQ(n.error(), "");
}

TEST(ServiceNotifier, FromEnvironmentReadsSocketAndWatchdog) {
  FakeManager m(true);
  EnvGuard env;
  env.set("NOTIFY_SOCKET", m.address());
  env.set("WATCHDOG_USEC", "2500000");
  {
    ServiceNotifier n = ServiceNotifier::from_environment();
    EXPECT_TRUE(n.enabled());
    EXPECT_EQ(n.watchdog_usec(), 2500000);  // no WATCHDOG_PID: ours
    EXPECT_TRUE(n.ready()) << n.error();
    EXPECT_EQ(m.receive(), "READY=1");
  }
  env.set("WATCHDOG_PID", std::to_string(::getpid()));
  EXPECT_EQ(ServiceNotifier::from_environment().watchdog_usec(), 2500000);
}

TEST(ServiceNotifier, WatchdogOfAnotherProcessIsNotOurs) {
  FakeManager m(false);
  EnvGuard env;
  env.set("NOTIFY_SOCKET", m.address());
  env.set("WATCHDOG_USEC", "2500000");
  for (const std::string& pid :
       {std::to_string(::getppid()), std::string("abc"), std::string("")}) {
    env.set("WATCHDOG_PID", pid);
    ServiceNotifier n = ServiceNotifier::from_environment();
    EXPECT_EQ(n.watchdog_usec(), 0) << "WATCHDOG_PID=" << pid;
    EXPECT_TRUE(n.enabled());
    EXPECT_TRUE(n.watchdog()) << n.error();  // the socket still works; systemd would ignore it
    EXPECT_EQ(m.receive(), "WATCHDOG=1");
  }
}

TEST(ServiceNotifier, JunkWatchdogUsecMeansNoWatchdog) {
  FakeManager m(false);
  EnvGuard env;
  env.set("NOTIFY_SOCKET", m.address());
  for (const char* junk : {"", "abc", "12x", "-5", "0", " 5", "1e6", "99999999999999999999999"}) {
    env.set("WATCHDOG_USEC", junk);
    ServiceNotifier n = ServiceNotifier::from_environment();
    EXPECT_EQ(n.watchdog_usec(), 0) << "WATCHDOG_USEC=\"" << junk << "\"";
    EXPECT_TRUE(n.ready()) << n.error();
    EXPECT_EQ(m.receive(), "READY=1");
  }
}

TEST(ServiceNotifier, BadAddressFailsEverySendNamingNotifySocket) {
  struct Case {
    std::string address, reason;
  };
  const std::vector<Case> cases = {
      {"run/x.sock", "absolute"},
      {"vsock:2:1234", "absolute"},
      {"", "empty"},
      {"@", "empty"},
      {"/" + std::string(200, 'a'), "too long"},
      {"@" + std::string(200, 'a'), "too long"},
  };
  for (const Case& c : cases) {
    ServiceNotifier n(c.address, 1000000);
    EXPECT_TRUE(n.enabled()) << c.address;  // under systemd, misconfigured: not "disabled"
    EXPECT_FALSE(n.ready()) << c.address;
    EXPECT_FALSE(n.watchdog()) << c.address;
    EXPECT_FALSE(n.status("x")) << c.address;
    const std::string e = n.error();
    EXPECT_NE(e.find("NOTIFY_SOCKET"), std::string::npos) << e;
    EXPECT_NE(e.find(c.reason), std::string::npos) << e;
  }
  // The same through the environment.
  EnvGuard env;
  env.set("NOTIFY_SOCKET", "relative/notify");
  ServiceNotifier n = ServiceNotifier::from_environment();
  EXPECT_TRUE(n.enabled());
  EXPECT_FALSE(n.ready());
  EXPECT_NE(n.error().find("NOTIFY_SOCKET=\"relative/notify\""), std::string::npos) << n.error();
}

TEST(ServiceNotifier, NoListenerFailsAndAListenerLaterSucceeds) {
  FakeManager first(false);  // for its temp dir
  const std::string path = first.address() + "-later";
  ServiceNotifier n(path, 0);
  EXPECT_FALSE(n.ready());
  EXPECT_NE(n.error().find("NOTIFY_SOCKET=\"" + path + "\""), std::string::npos) << n.error();
  EXPECT_NE(n.error().find("sendto"), std::string::npos) << n.error();
  // The manager appears (systemd restarted): the same notifier gets through, and the error
  // describes the last send, so it is cleared.
  FakeManager later(path);
  EXPECT_TRUE(n.ready()) << n.error();
  EXPECT_EQ(n.error(), "");
  EXPECT_EQ(later.receive(), "READY=1");
}

// systemd that stopped reading: the pings fail with EAGAIN instead of stalling the supervisor.
// (Were watchdog() to block, this test would hang, and the CTest timeout would report it.)
TEST(ServiceNotifier, FullSocketMakesWatchdogFailRatherThanBlock) {
  FakeManager m(false);
  ServiceNotifier n(m.address(), 1000000);
  int sent = 0;
  bool failed = false;
  for (int i = 0; i < 1'000'000 && !failed; ++i) {
    if (n.watchdog())
      ++sent;
    else
      failed = true;
  }
  ASSERT_TRUE(failed) << "a never-read socket took a million datagrams";
  EXPECT_GT(sent, 0);
  EXPECT_NE(n.error().find(std::strerror(EAGAIN)), std::string::npos) << n.error();
  // Once the manager reads again, pings get through.
  ASSERT_EQ(m.receive(), "WATCHDOG=1");
  EXPECT_TRUE(n.watchdog()) << n.error();
}

// STOPPING=1 is the last datagram, even with the supervisor's thread petting while another
// thread stops the service (a WATCHDOG=1 after STOPPING=1 once failed the ServiceHil watchdog
// test in CI).
TEST(ServiceNotifier, NoWatchdogAfterStopping) {
  FakeManager m(false);
  for (int round = 0; round < 50; ++round) {
    ServiceNotifier n(m.address(), 1000000);
    std::atomic<bool> quit{false}, read_all{false};
    std::atomic<int> pets{0};
    // The manager reads as it comes, and the supervisor waits for it: an AF_UNIX datagram
    // socket queues only a few (10 by default, net.unix.max_dgram_qlen) before sends fail with
    // EAGAIN, and STOPPING=1 must not be the one that fails.
    std::vector<std::string> got;
    std::atomic<int> received{0};
    std::thread manager([&] {
      for (;;) {
        const bool last = read_all.load();
        while (!m.empty()) {
          got.push_back(m.receive().value_or("(timeout)"));
          ++received;
        }
        if (last) break;
        std::this_thread::yield();
      }
    });
    std::thread supervisor([&] {  // pets as soon as the last one was read
      while (!quit.load()) {
        if (n.watchdog()) ++pets;
        while (!quit.load() && received.load() < pets.load()) std::this_thread::yield();
      }
    });
    while (received.load() < 3) std::this_thread::yield();
    const bool stopped = n.stopping();
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
    quit = true;
    supervisor.join();
    const bool pet_after = n.watchdog();
    read_all = true;
    manager.join();
    EXPECT_TRUE(stopped) << round << ": " << n.error();
    EXPECT_FALSE(pet_after) << round;
    ASSERT_FALSE(got.empty()) << round;
    EXPECT_EQ(got.back(), "STOPPING=1") << round << ": " << got.size() << " datagrams";
    EXPECT_EQ(static_cast<int>(got.size()) - 1, pets.load()) << round;
  }
}

TEST(ServiceNotifier, SendsAllocateNothingAfterConstruction) {
  FakeManager m(false);
  ServiceNotifier n(m.address(), 1000000);
  ServiceNotifier bad("relative", 1000000);
  ServiceNotifier nobody(m.address() + "-nobody", 1000000);
  ASSERT_EQ(probe_news(), 2);  // the counter itself works
  bool ok = true, bad_ok = true;
  const Allocations a = count_allocations([&] {
    ok = n.ready() && n.watchdog() && n.status(std::string_view("running, 250 chars max")) &&
         n.stopping();
    bad_ok = bad.watchdog() || bad.ready() || nobody.watchdog();
  });
  EXPECT_TRUE(ok);
  EXPECT_FALSE(bad_ok);
  EXPECT_EQ(a.news, 0);
  if (a.mallocs >= 0) {
    EXPECT_EQ(a.mallocs, 0);
  }
}

TEST(ServiceNotifier, MovedNotifierKeepsTheSocketAndTheSourceIsDisabled) {
  FakeManager m(false);
  ServiceNotifier a(m.address(), 3000000);
  ServiceNotifier b(std::move(a));
  EXPECT_TRUE(b.enabled());
  EXPECT_EQ(b.watchdog_usec(), 3000000);
  EXPECT_TRUE(b.ready());
  EXPECT_EQ(m.receive(), "READY=1");
  EXPECT_FALSE(a.enabled());  // NOLINT(bugprone-use-after-move): documented state
  EXPECT_TRUE(a.ready());
  ServiceNotifier c;
  c = std::move(b);
  EXPECT_TRUE(c.watchdog());
  EXPECT_EQ(m.receive(), "WATCHDOG=1");
}
