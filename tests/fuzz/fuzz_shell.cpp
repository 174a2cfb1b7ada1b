// fuzz_shell: the diagnostics shell's whole input path (firmware/shell/: the line editor, the
// command-line splitter, the command table with its guards, the parameter store behind it) on
// arbitrary bytes, as a serial console would deliver them, split at arbitrary points. No
// exception may escape and no sanitizer may fire. Beyond crashes:
// - a session is unlocked only if the input typed every character of the configured password
//   (line editing may put them in any order; Tab completion and history are off while a
//   password is being typed, so nothing else can supply them);
// - a mutating command never reaches the loop from a locked session (the OperatorLink's ring
//   stays empty unless the session was unlocked);
// - the output is bounded by the input (no amplification a client could use to flood a UART).
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>
#include <string_view>

#include "firmware/operator_link.hpp"
#include "firmware/robot_config.hpp"
#include "firmware/service/log.hpp"
#include "firmware/shell/param_store.hpp"
#include "firmware/shell/shell.hpp"
#include "tests/fuzz/fuzz_check.hpp"

namespace {

using namespace nearfar::firmware;

// sha512crypt at its minimum cost, so that an unlock attempt does not dominate an input.
constexpr std::string_view kPassword = "fuzz-pass";
constexpr std::string_view kHash =
    "$6$rounds=1000$fuzzsalt$8RfLalGa55GbDmYaPkIYzkckWw8VnrmjcB8fxK1h0hAZUtvDXxu4n4SVScI0QBFPMF4"
    "Dwz2TWyyEwCN7qJ4Xd/";

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  // Per input, ring only, one entry per input byte at most: its audit trail says whether the
  // session was ever unlocked (a session may unlock, act and lock again within one read).
  service::Log log(4096, nullptr);
  static const RobotConfig base = [] {
    RobotConfig c;
    c.shell.password_hash = std::string(kHash);
    return c;
  }();
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  OperatorLink link;
  shell::ParamStore params(base, "");
  shell::ShellServices sv;
  sv.link = &link;
  sv.params = &params;
  sv.log = &log;
  bool rebooted = false;
  sv.reboot = [&rebooted] { rebooted = true; };
  sv.version = "fuzz";
  sv.hal = "none";
  sv.config = base.shell;
  shell::Shell sh(std::move(sv));
  shell::Session session("fuzz");
  std::string out = sh.open(session);
  // The first byte picks where the input is cut into reads, as a UART driver would.
  const std::size_t chunk = size > 0 ? 1 + data[0] % 64 : 1;
  for (std::size_t at = 0; at < size && !session.closed; at += chunk)
    out += sh.receive(session, input.substr(at, chunk));
  bool was_unlocked = session.unlocked;
  for (const service::LogEntry& e : log.tail(4096))
    was_unlocked = was_unlocked || e.text == "unlocked";
  // Every character of the password, as often as it occurs there, among the typed bytes.
  int need[256] = {};
  for (const char c : kPassword) ++need[static_cast<unsigned char>(c)];
  for (const char c : input) --need[static_cast<unsigned char>(c)];
  bool has_password = true;
  for (const int n : need) has_password = has_password && n <= 0;
  // Unlocked only with the password.
  FUZZ_CHECK(!was_unlocked || has_password);
  // `hold` only stops, so anyone may send it; everything else that reaches the loop moves the
  // robot and needs an unlocked session.
  bool moving = false;
  while (link.next_command([&moving](const OperatorCommand& c) {
    moving = moving || c.kind != OperatorCommand::Kind::hold;
  })) {
  }
  FUZZ_CHECK(!moving || was_unlocked);
  FUZZ_CHECK(!rebooted || was_unlocked);
  // Bounded output: help is the longest reply (~2 kB) to the shortest line ("help\r").
  FUZZ_CHECK(out.size() <= 8192 + 1024 * size);
  return 0;
}
