// The diagnostics shell's command table on a real OperatorLink, ParamStore and Log: what a locked
// session may do, unlocking (never echoed, never in the history, guessing locked out), the
// guard that keeps the operator's jog from fighting autonomy, estop from anyone, the audit
// trail, and the idle lock (on an injected wall clock).
#include "firmware/shell/shell.hpp"

#include <crypt.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

using namespace nearfar;
using namespace nearfar::firmware;
using namespace nearfar::firmware::shell;

namespace {

constexpr std::int64_t kSecond = 1'000'000'000;
constexpr const char* kPassword = "robot-unlock-1";
constexpr const char* kOrigin = "test:tty1";

bool has(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

// What `mkpasswd -m sha-512 -R 1000 -S testsalt` prints, made with libcrypt itself.
std::string sha512crypt(const char* password) {
  auto data = std::make_unique<crypt_data>();
  const char* h = crypt_rn(password, "$6$rounds=1000$testsalt$", data.get(), sizeof(crypt_data));
  return h && h[0] != '*' ? h : "";
}

// A drive that only counts: the shell's estop must reach DriveBase::quick_stop directly.
class CountingDrive final : public hal::DriveBase {
 public:
  int quick_stops = 0;
  std::string_view name() const override { return "counting drive"; }
  bool configure() override { return true; }
  bool activate() override { return true; }
  void deactivate() override {}
  bool recover() override { return true; }
  hal::DeviceStatus status() const override { return {}; }
  hal::DriveLimits limits() const override { return {}; }
  hal::DriveState drive_state() const override { return hal::DriveState::enabled; }
  void command(const hal::WheelCommand&) override {}
  void quick_stop() override { ++quick_stops; }
  bool reset_fault() override { return true; }
  bool read_latest(hal::WheelOdometry&) override { return false; }
};

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};

// One shell with everything it talks to. Members in construction order: the shell last.
struct Rig {
  explicit Rig(std::string hash = sha512crypt(kPassword))
      : overlay((std::filesystem::temp_directory_path() /
                 ("nearfar_shell_" + std::to_string(::getpid()) + "_" + std::to_string(++made) +
                  ".yaml"))
                    .string()),
        sink(std::tmpfile()),
        log(200, sink.get()),
        params(config_with(hash), overlay),
        shell(services(hash)),
        session(kOrigin) {
    shell.open(session);
  }
  ~Rig() {
    std::filesystem::remove(overlay);
    std::filesystem::remove(overlay + ".tmp");
  }
  Rig(const Rig&) = delete;
  Rig& operator=(const Rig&) = delete;

  static RobotConfig config_with(const std::string& hash) {
    RobotConfig c;
    c.shell.password_hash = hash;
    return c;
  }
  ShellServices services(const std::string& hash) {
    ShellServices sv;
    sv.link = &link;
    sv.params = &params;
    sv.log = &log;
    sv.record.start = [this](std::string& m) {
      hooks.push_back("start");
      m = "recording to /tmp/x";
      return true;
    };
    sv.record.stop = [this](std::string& m) {
      hooks.push_back("stop");
      m = "stopped";
      return true;
    };
    sv.record.status = [this] {
      hooks.push_back("status");
      return std::string("off (test hook)");
    };
    sv.reboot = [this] { hooks.push_back("reboot"); };
    sv.farod = [] { return std::string("FAR-OD: 42 frames (test hook)\n"); };
    sv.wall_now = [this] { return now; };
    sv.version = "9.8.7-test";
    sv.hal = "sim";
    sv.config = config_with(hash).shell;
    return sv;
  }

  std::string run(const std::string& line) { return shell.execute(session, line); }
  // Unlocks through execute(), as a pasted line would: the reply to the password.
  std::string unlock(Session& s) {
    EXPECT_EQ(shell.execute(s, "unlock"), "");
    EXPECT_TRUE(s.awaiting_password);
    return shell.execute(s, kPassword);
  }
  std::string unlock() { return unlock(session); }
  void view(Autonomy a, hal::DriveState d) {
    OperatorView& v = link.write_view();
    v.autonomy = a;
    v.drive_state = d;
    link.publish();
  }
  std::vector<OperatorCommand> drain() {
    std::vector<OperatorCommand> out;
    while (link.next_command([&](const OperatorCommand& c) { out.push_back(c); })) {
    }
    return out;
  }
  // The log entries written since `mark` (a value of log.written()).
  std::vector<service::LogEntry> since(std::uint64_t mark) const {
    return log.tail(static_cast<std::size_t>(log.written() - mark));
  }
  std::string sink_text() const {
    std::fflush(sink.get());
    std::rewind(sink.get());
    std::string text;
    char buf[4096];
    for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, sink.get())) > 0;) text.append(buf, n);
    return text;
  }
  int count(const std::string& hook) const {
    int n = 0;
    for (const std::string& h : hooks) n += h == hook;
    return n;
  }

  static inline int made = 0;
  std::string overlay;
  std::unique_ptr<std::FILE, FileCloser> sink;
  service::Log log;
  OperatorLink link;
  ParamStore params;
  std::vector<std::string> hooks;
  std::int64_t now = 1000 * kSecond;
  Shell shell;
  Session session;
};

const std::vector<std::string> kConfigCommands = {"param set loop.budget_ms 250", "param save",
                                                  "log level debug", "record start", "record stop"};
const std::vector<std::string> kActuationCommands = {
    "drive 0.5 0", "drive 0.5 0 1 force", "estop clear", "estop clear force", "resume", "goal 5 1",
    "reboot",      "reboot force"};

}  // namespace

TEST(ShellCommands, RequiresLinkParamsAndLog) {
  Rig r;
  ShellServices sv = r.services(r.params.config().shell.password_hash);
  sv.link = nullptr;
  EXPECT_THROW(Shell{sv}, std::invalid_argument);
  sv = r.services("");
  sv.params = nullptr;
  EXPECT_THROW(Shell{sv}, std::invalid_argument);
  sv = r.services("");
  sv.log = nullptr;
  EXPECT_THROW(Shell{sv}, std::invalid_argument);
}

TEST(ShellCommands, ReadOnlyCommandsAnswerWhileLocked) {
  Rig r;
  ASSERT_FALSE(r.params.config().shell.password_hash.empty());
  r.log.write(service::Level::warning, "laser", "no scan for 200 ms");
  struct Case {
    std::string line, expect;
  };
  const std::vector<Case> cases = {
      {"help", "drive V W [SECONDS] [force]"},
      {"help drive", "jog: V m/s forward"},
      {"version", "9.8.7-test"},
      {"param list", "loop.budget_ms"},
      {"param get loop.budget_ms", "loop.budget_ms = " + r.params.get("loop.budget_ms")},
      {"log tail", "laser: no scan for 200 ms"},
      {"log tail 1", "no scan"},
      {"log level", "log level: info"},
      {"record status", "recording: off (test hook)"},
      {"farod", "FAR-OD: 42 frames (test hook)"},
      {"status", "has not published"},
      {"map", "has not published"},
  };
  for (const Case& c : cases) {
    const std::string reply = r.run(c.line);
    EXPECT_TRUE(has(reply, c.expect)) << c.line << " ->\n" << reply;
    EXPECT_FALSE(has(reply, "refused")) << c.line << " ->\n" << reply;
  }
  EXPECT_FALSE(has(r.run("help drive"), "param list")) << "one command's help only";
  EXPECT_FALSE(r.session.unlocked);
  EXPECT_TRUE(r.drain().empty());
  EXPECT_EQ(r.count("start") + r.count("stop") + r.count("reboot"), 0);
}

TEST(ShellCommands, ConfigAndActuationAreRefusedWhileLocked) {
  Rig r;
  CountingDrive drive;
  r.link.attach_drive(&drive);
  const std::string budget = r.params.get("loop.budget_ms");
  std::vector<std::string> lines = kConfigCommands;
  lines.insert(lines.end(), kActuationCommands.begin(), kActuationCommands.end());
  for (const std::string& line : lines) {
    const std::uint64_t mark = r.log.written();
    const std::string reply = r.run(line);
    EXPECT_TRUE(has(reply, "refused")) << line << " ->\n" << reply;
    EXPECT_TRUE(has(reply, "unlock")) << line << " ->\n" << reply;
    // The refusal is on the record, with where it came from.
    const auto entries = r.since(mark);
    ASSERT_EQ(entries.size(), 1u) << line;
    EXPECT_EQ(entries[0].origin, std::string("shell ") + kOrigin);
    EXPECT_TRUE(has(entries[0].text, "refused")) << entries[0].text;
  }
  EXPECT_TRUE(r.drain().empty()) << "a refused command reached the loop";
  EXPECT_TRUE(r.hooks.empty()) << r.hooks.front();
  EXPECT_EQ(r.params.get("loop.budget_ms"), budget);
  EXPECT_FALSE(r.params.unsaved());
  EXPECT_FALSE(std::filesystem::exists(r.overlay));
  EXPECT_EQ(r.log.level(), service::Level::info);
  EXPECT_EQ(r.link.estop_requests(), 0u);
  EXPECT_EQ(drive.quick_stops, 0);
}

TEST(ShellCommands, UnlockAsksForThePasswordWithoutEchoingIt) {
  Rig r;
  const std::string asked = r.shell.receive(r.session, "unlock\r");
  EXPECT_TRUE(r.session.awaiting_password);
  EXPECT_TRUE(has(asked, "password: ")) << asked;
  const std::string answered = r.shell.receive(r.session, std::string(kPassword) + "\r");
  EXPECT_TRUE(r.session.unlocked);
  EXPECT_TRUE(has(answered, "unlocked")) << answered;
  EXPECT_TRUE(has(answered, std::string(std::string_view(kPassword).size(), '*'))) << answered;
  EXPECT_FALSE(has(asked + answered, kPassword)) << answered;
  for (const std::string& h : r.session.editor.history()) EXPECT_FALSE(has(h, kPassword)) << h;
  ASSERT_FALSE(r.session.editor.history().empty());
  EXPECT_EQ(r.session.editor.history().back(), "unlock");
  // Up-arrow brings back `unlock`, never the password.
  EXPECT_FALSE(has(r.shell.receive(r.session, "\x1b[A"), kPassword));
  for (const service::LogEntry& e : r.log.tail(100)) EXPECT_FALSE(has(e.text, kPassword));
  EXPECT_FALSE(has(r.sink_text(), kPassword));
  EXPECT_TRUE(has(r.sink_text(), std::string("shell ") + kOrigin + ": unlocked"));
}

TEST(ShellCommands, APastedUnlockAndPasswordAreNotEchoedEither) {
  Rig r;
  const std::string out =
      r.shell.receive(r.session, "unlock\r" + std::string(kPassword) + "\rhold\r");
  EXPECT_TRUE(r.session.unlocked) << out;
  EXPECT_FALSE(has(out, kPassword)) << out;
  for (const std::string& h : r.session.editor.history()) EXPECT_FALSE(has(h, kPassword)) << h;
  const auto sent = r.drain();
  ASSERT_EQ(sent.size(), 1u);
  EXPECT_EQ(sent[0].kind, OperatorCommand::Kind::hold);
}

TEST(ShellCommands, APasswordIsTakenAsTypedNotSplitIntoWords) {
  // Spaces, '#' (a comment to the command splitter) and quotes are all part of a password.
  const char* password = R"(my pass #1 "q" \x)";
  Rig r(sha512crypt(password));
  r.shell.receive(r.session, "unlock\r");
  const std::string out = r.shell.receive(r.session, std::string(password) + "\r");
  EXPECT_TRUE(r.session.unlocked) << out;
  EXPECT_FALSE(has(out, password));
  // The password inline is refused, not checked.
  Rig inline_rig;
  EXPECT_TRUE(has(inline_rig.run(std::string("unlock ") + kPassword), "usage: unlock"));
  EXPECT_FALSE(inline_rig.session.awaiting_password);
  EXPECT_FALSE(inline_rig.session.unlocked);
}

TEST(ShellCommands, AWrongPasswordIsRefused) {
  Rig r;
  r.shell.receive(r.session, "unlock\r");
  const std::string out = r.shell.receive(r.session, "robot-unlock-2\r");
  EXPECT_TRUE(has(out, "refused: wrong password")) << out;
  EXPECT_FALSE(r.session.unlocked);
  EXPECT_FALSE(r.session.awaiting_password);
  EXPECT_TRUE(has(r.run("param set loop.budget_ms 250"), "unlock"));
  bool logged = false;
  for (const service::LogEntry& e : r.log.tail(10)) logged |= has(e.text, "wrong password");
  EXPECT_TRUE(logged);
  // ^C at the prompt cancels it: the next line is a command again, and no attempt was made.
  r.shell.receive(r.session, "unlock\r");
  r.shell.receive(r.session, "\x03");
  EXPECT_FALSE(r.session.awaiting_password);
  r.shell.receive(r.session, "hold\r");
  ASSERT_EQ(r.drain().size(), 1u);
}

TEST(ShellCommands, RepeatedFailuresLockUnlockingOutEvenForTheRightPassword) {
  Rig r;
  for (int i = 0; i < 5; ++i) {
    ASSERT_EQ(r.run("unlock"), "");
    EXPECT_TRUE(has(r.run("guess-" + std::to_string(i)), "wrong password"));
    r.now += kSecond;
  }
  const std::string refused = r.unlock();
  EXPECT_TRUE(has(refused, "too many failed unlocks")) << refused;
  EXPECT_FALSE(r.session.unlocked);
  // The guard is the shell's, not the session's: a new session gains nothing.
  Session other("test:tty2");
  r.shell.open(other);
  EXPECT_TRUE(has(r.unlock(other), "too many failed unlocks"));
  EXPECT_FALSE(other.unlocked);
  // Once the lockout is over the right password works again.
  r.now += 61 * kSecond;
  EXPECT_TRUE(has(r.unlock(), "unlocked"));
  EXPECT_TRUE(r.session.unlocked);
}

TEST(ShellCommands, UnlockingIsRefusedWithoutAPasswordHash) {
  Rig r("");
  const std::string out = r.run("unlock");
  EXPECT_TRUE(has(out, "read-only")) << out;
  EXPECT_FALSE(r.session.awaiting_password);
  EXPECT_FALSE(r.session.unlocked);
}

TEST(ShellCommands, DriveIsRefusedWhileAutonomyDrivesUnlessForced) {
  Rig r;
  ASSERT_TRUE(has(r.unlock(), "unlocked"));
  r.view(Autonomy::autonomous, hal::DriveState::enabled);
  for (const char* line : {"drive 0.5 0", "drive 0.5 0 2", "reboot"}) {
    const std::string reply = r.run(line);
    EXPECT_TRUE(has(reply, "refused: autonomy has the drives enabled")) << line << ": " << reply;
    EXPECT_TRUE(has(reply, "force")) << reply;
  }
  EXPECT_TRUE(r.drain().empty());
  EXPECT_EQ(r.count("reboot"), 0);

  r.now += kSecond;
  const std::string reply = r.run("drive 0.5 -0.25 2.5 force");
  EXPECT_TRUE(has(reply, "jogging")) << reply;
  auto sent = r.drain();
  ASSERT_EQ(sent.size(), 1u);
  EXPECT_EQ(sent[0].kind, OperatorCommand::Kind::jog);
  EXPECT_DOUBLE_EQ(sent[0].a, 0.5);
  EXPECT_DOUBLE_EQ(sent[0].b, -0.25);
  EXPECT_EQ(sent[0].duration_ns, 2'500'000'000);
  EXPECT_EQ(sent[0].requested_ns, r.now);

  EXPECT_TRUE(has(r.run("drive 0.3 0 force"), "jogging"));
  sent = r.drain();
  ASSERT_EQ(sent.size(), 1u);
  EXPECT_EQ(sent[0].duration_ns, kSecond) << "the default jog is 1 s";
}

TEST(ShellCommands, DriveIsAcceptedWithoutForceWhileHolding) {
  Rig r;
  ASSERT_TRUE(has(r.unlock(), "unlocked"));
  r.view(Autonomy::hold, hal::DriveState::enabled);
  EXPECT_TRUE(has(r.run("drive 0.4 0.1"), "jogging"));
  const auto sent = r.drain();
  ASSERT_EQ(sent.size(), 1u);
  EXPECT_EQ(sent[0].kind, OperatorCommand::Kind::jog);
  EXPECT_DOUBLE_EQ(sent[0].a, 0.4);
  EXPECT_DOUBLE_EQ(sent[0].b, 0.1);
  EXPECT_EQ(sent[0].duration_ns, kSecond);
  // In estop the shell refuses the jog itself.
  r.view(Autonomy::estop, hal::DriveState::quick_stop);
  EXPECT_TRUE(has(r.run("drive 0.4 0.1 force"), "estop"));
  EXPECT_TRUE(r.drain().empty());
}

TEST(ShellCommands, BadDriveNumbersAreRefusedWithUsage) {
  Rig r;
  ASSERT_TRUE(has(r.unlock(), "unlocked"));
  r.view(Autonomy::hold, hal::DriveState::enabled);
  for (const char* line : {"drive 9 0", "drive x 0", "drive 0.5 0 999", "drive 0.5 0 999 force",
                           "drive 0.5", "drive 0.5 0 1 2", "drive 0.5 nan", "drive 0 4",
                           "drive 0.5 0 0.01", "drive 0.5 0 -1", "drive +0.5 0"}) {
    const std::string reply = r.run(line);
    EXPECT_EQ(reply.rfind("usage: drive V W", 0), 0u) << line << ": " << reply;
  }
  EXPECT_TRUE(r.drain().empty());
}

TEST(ShellCommands, EstopQuickStopsTheDriveEvenWhenLocked) {
  Rig r;
  CountingDrive drive;
  r.link.attach_drive(&drive);
  ASSERT_FALSE(r.session.unlocked);
  const std::uint64_t mark = r.log.written();
  const std::string reply = r.run("estop");
  EXPECT_TRUE(has(reply, "ESTOP")) << reply;
  EXPECT_EQ(drive.quick_stops, 1);
  EXPECT_EQ(r.link.estop_requests(), 1u);
  EXPECT_GT(r.link.estop_wall_ns(), 0);
  EXPECT_TRUE(r.drain().empty()) << "estop goes around the ring";
  const auto entries = r.since(mark);
  ASSERT_EQ(entries.size(), 1u);
  EXPECT_EQ(entries[0].level, service::Level::notice);
  EXPECT_EQ(entries[0].origin, std::string("shell ") + kOrigin);
  // While autonomy drives, too: estop needs neither unlock nor force.
  r.view(Autonomy::autonomous, hal::DriveState::enabled);
  r.run("estop");
  EXPECT_EQ(drive.quick_stops, 2);
  EXPECT_EQ(r.link.estop_requests(), 2u);
}

TEST(ShellCommands, EstopClearSendsClearEstop) {
  Rig r;
  ASSERT_TRUE(has(r.unlock(), "unlocked"));
  r.view(Autonomy::hold, hal::DriveState::enabled);
  EXPECT_TRUE(has(r.run("estop clear"), "not in estop"));
  EXPECT_TRUE(r.drain().empty());
  r.view(Autonomy::estop, hal::DriveState::quick_stop);
  EXPECT_TRUE(has(r.run("estop clear"), "estop cleared"));
  const auto sent = r.drain();
  ASSERT_EQ(sent.size(), 1u);
  EXPECT_EQ(sent[0].kind, OperatorCommand::Kind::clear_estop);
  EXPECT_EQ(sent[0].requested_ns, r.now);
  // In estop, resume and goal are the shell's to refuse.
  EXPECT_TRUE(has(r.run("resume"), "refused: in estop"));
  EXPECT_TRUE(has(r.run("goal 3 4"), "refused: in estop"));
  EXPECT_TRUE(r.drain().empty());
}

TEST(ShellCommands, HoldReachesTheLoopWhileLocked) {
  Rig r;
  r.view(Autonomy::autonomous, hal::DriveState::enabled);
  EXPECT_TRUE(has(r.run("hold"), "holding"));
  const auto sent = r.drain();
  ASSERT_EQ(sent.size(), 1u);
  EXPECT_EQ(sent[0].kind, OperatorCommand::Kind::hold);
  EXPECT_EQ(sent[0].requested_ns, r.now);
}

TEST(ShellCommands, GoalAndResumeReachTheLoopAfterUnlock) {
  Rig r;
  ASSERT_TRUE(has(r.unlock(), "unlocked"));
  r.view(Autonomy::autonomous, hal::DriveState::enabled);  // no force needed for these
  EXPECT_TRUE(has(r.run("goal 12.5 -3"), "driving to"));
  EXPECT_TRUE(has(r.run("resume"), "resumed"));
  EXPECT_TRUE(has(r.run("goal 1e6 0"), "usage: goal"));
  const auto sent = r.drain();
  ASSERT_EQ(sent.size(), 2u);
  EXPECT_EQ(sent[0].kind, OperatorCommand::Kind::goal);
  EXPECT_DOUBLE_EQ(sent[0].a, 12.5);
  EXPECT_DOUBLE_EQ(sent[0].b, -3.0);
  EXPECT_EQ(sent[1].kind, OperatorCommand::Kind::resume);
}

TEST(ShellCommands, EveryMutatingCommandIsLoggedWithItsOrigin) {
  Rig r;
  CountingDrive drive;
  r.link.attach_drive(&drive);
  std::uint64_t mark = r.log.written();
  ASSERT_TRUE(has(r.unlock(), "unlocked"));
  struct Case {
    std::string line, logged;
  };
  const std::vector<Case> cases = {
      {"param set loop.budget_ms 250", "param set loop.budget_ms 250: accepted"},
      {"param set loop.budget_ms 1", "param set loop.budget_ms 1: refused"},
      {"param save", "param save: saved"},
      {"log level debug", "log level debug"},
      {"record start", "record start"},
      {"record stop", "record stop"},
      {"hold", "hold"},
      {"drive 0.5 0 force", "drive 0.5 0 force: accepted"},
      {"goal 5 1", "goal 5 1"},
      {"resume", "resume"},
      {"estop", "ESTOP"},
      {"estop clear", "estop clear"},
      {"reboot", "reboot"},
      {"lock", "locked"},
  };
  std::vector<std::pair<std::string, std::string>> expected = {{"unlock", "unlocked"}};
  for (const Case& c : cases) expected.emplace_back(c.line, c.logged);
  std::vector<service::LogEntry> entries = r.since(mark);
  for (const Case& c : cases) {
    if (c.line == "estop clear") r.view(Autonomy::estop, hal::DriveState::quick_stop);
    if (c.line == "reboot") r.view(Autonomy::hold, hal::DriveState::enabled);
    mark = r.log.written();
    r.run(c.line);
    for (const service::LogEntry& e : r.since(mark)) entries.push_back(e);
  }
  ASSERT_EQ(entries.size(), expected.size());
  for (std::size_t i = 0; i < entries.size(); ++i) {
    EXPECT_EQ(entries[i].level, service::Level::notice) << expected[i].first;
    EXPECT_EQ(entries[i].origin, std::string("shell ") + kOrigin) << expected[i].first;
    EXPECT_TRUE(has(entries[i].text, expected[i].second))
        << expected[i].first << " logged '" << entries[i].text << "'";
  }
  EXPECT_EQ(r.count("start"), 1);
  EXPECT_EQ(r.count("stop"), 1);
  EXPECT_EQ(r.count("reboot"), 1);
  EXPECT_TRUE(std::filesystem::exists(r.overlay));
  EXPECT_EQ(r.log.level(), service::Level::debug);
  // The sink has them too (the journal's copy).
  EXPECT_TRUE(has(r.sink_text(), std::string("shell ") + kOrigin + ": param save"));
}

TEST(ShellCommands, AnIdleUnlockedSessionLocksAfterTheTimeout) {
  Rig r;
  const std::int64_t timeout = r.params.config().shell.unlock_timeout_ns;
  ASSERT_TRUE(has(r.unlock(), "unlocked"));
  // Any command is activity: just inside the timeout each time, it stays unlocked.
  r.now += timeout - kSecond;
  r.run("param get loop.budget_ms");
  r.now += timeout - kSecond;
  EXPECT_TRUE(has(r.run("param set loop.budget_ms 250"), "loop.budget_ms = 250"));
  EXPECT_TRUE(r.session.unlocked);
  // Then idle for longer than the timeout.
  r.now += timeout + 1;
  const std::uint64_t mark = r.log.written();
  const std::string reply = r.run("param set loop.budget_ms 260");
  EXPECT_TRUE(has(reply, "unlock")) << reply;
  EXPECT_FALSE(r.session.unlocked);
  EXPECT_EQ(r.params.get("loop.budget_ms"), "250");
  const auto entries = r.since(mark);
  ASSERT_FALSE(entries.empty());
  EXPECT_TRUE(has(entries[0].text, "locked: idle")) << entries[0].text;
  EXPECT_EQ(entries[0].origin, std::string("shell ") + kOrigin);
}

// The idle clock measures time spent unlocked: a password typed after a long pause at the
// prompt must not be undone by the next command.
TEST(ShellCommands, ASlowPasswordDoesNotCountAsIdleTimeOnceUnlocked) {
  Rig r;
  const std::int64_t timeout = r.params.config().shell.unlock_timeout_ns;
  ASSERT_EQ(r.run("unlock"), "");
  r.now += timeout + kSecond;  // the operator looked the password up
  ASSERT_TRUE(has(r.run(kPassword), "unlocked"));
  r.now += kSecond;
  const std::string reply = r.run("param set loop.budget_ms 250");
  EXPECT_TRUE(r.session.unlocked) << "locked 1 s after unlocking: " << reply;
  EXPECT_TRUE(has(reply, "loop.budget_ms = 250")) << reply;
}

TEST(ShellCommands, LockAndExit) {
  Rig r;
  ASSERT_TRUE(has(r.unlock(), "unlocked"));
  EXPECT_EQ(r.run("lock"), "locked\n");
  EXPECT_FALSE(r.session.unlocked);
  EXPECT_TRUE(has(r.run("param set loop.budget_ms 250"), "unlock"));
  ASSERT_TRUE(has(r.unlock(), "unlocked"));
  const std::uint64_t mark = r.log.written();
  const std::string out = r.shell.receive(r.session, "exit\rhold\r");
  EXPECT_TRUE(has(out, "bye")) << out;
  EXPECT_TRUE(r.session.closed);
  EXPECT_FALSE(r.session.unlocked);
  EXPECT_TRUE(r.drain().empty()) << "a line after exit ran";
  const auto entries = r.since(mark);
  ASSERT_EQ(entries.size(), 1u);
  EXPECT_TRUE(has(entries[0].text, "session ended")) << entries[0].text;
  // ^D on an empty line ends a session too.
  Session other("test:tty2");
  r.shell.open(other);
  EXPECT_TRUE(has(r.shell.receive(other, "\x04"), "bye"));
  EXPECT_TRUE(other.closed);
  // An unlock is per session.
  Session third("test:tty3"), fourth("test:tty4");
  r.shell.open(third);
  r.shell.open(fourth);
  ASSERT_TRUE(has(r.unlock(fourth), "unlocked"));
  EXPECT_TRUE(has(r.shell.execute(third, "param save"), "unlock"));
  EXPECT_FALSE(third.unlocked);
}
