#pragma once
// The diagnostics shell's commands (PX4's nsh, Zephyr's shell): what an engineer types on the
// robot's serial console, a pty or the local Unix socket. Three classes of command:
//   read-only  help version status top sensors map farod param list|get log tail
//              record status estop hold lock unlock exit   (always; estop and hold only stop)
//   config     param set|save, log level LEVEL, record start|stop          (after unlock)
//   actuation  drive V W [S], estop clear, resume, goal X Y, reboot         (after unlock, and
//              refused while autonomy has the drives enabled unless the last word is `force`)
// `unlock` asks for the password (not echoed, never in history) and checks it against the
// crypt(5) hash in the config; repeated failures lock unlocking out for a while. Every mutating
// command is logged with its origin ("shell pty:/dev/pts/3"). There is no way out to a system
// shell: the command table below is all there is. One Shell serves every session, on the
// shell's own thread; it never blocks the loop (it talks to it through the OperatorLink).
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "firmware/operator_link.hpp"
#include "firmware/robot_config.hpp"
#include "firmware/service/log.hpp"
#include "firmware/shell/line_editor.hpp"
#include "firmware/shell/param_store.hpp"
#include "firmware/shell/password.hpp"
#include "firmware/shell/thread_cpu.hpp"

namespace nearfar::firmware::shell {

// Operator-started recording (firmware/record_control.hpp), as three calls so that the shell
// does not depend on the recorder.
struct RecordHooks {
  std::function<bool(std::string&)> start, stop;  // true, or false and why, in the message
  std::function<std::string()> status;
};

struct ShellServices {
  OperatorLink* link = nullptr;                  // required
  ParamStore* params = nullptr;                  // required
  service::Log* log = nullptr;                   // required
  RecordHooks record;                            // empty: `record` says recording is not available
  std::function<void()> reboot;                  // null: `reboot` is not available
  std::function<std::string()> driver_counters;  // mixed/linux: SCIP and CANopen counters
  std::function<std::string()> farod;            // null: FAR-OD is not running
  std::function<std::int64_t()> wall_now;        // ns; null: hal::wall_ns()
  std::string version, hal;
  ShellConfig config;
};

struct Session {
  explicit Session(std::string origin_name);
  std::string origin;  // "pty:/dev/pts/3", "serial:/dev/ttyS1", "unix:uid=1000 pid=42"
  LineEditor editor;
  bool unlocked = false;
  bool awaiting_password = false;
  bool closed = false;  // the user said exit (or ^D): the server may hang up
  std::int64_t last_activity_ns = 0;
};

class Shell {
 public:
  explicit Shell(ShellServices services);  // throws std::invalid_argument without a required one

  // The banner and the first prompt.
  std::string open(Session& s);
  // Bytes from the session's terminal; returns the bytes to send back (CRLF line ends).
  std::string receive(Session& s, std::string_view bytes);
  // One complete line: the command's reply ("\n" line ends). What receive() does per line.
  std::string execute(Session& s, std::string_view line);

  std::vector<std::string> command_names() const;

 private:
  enum class Class { read, config, actuation };
  struct Command {
    std::string name, usage, help;
    Class cls;
    std::string (Shell::*run)(Session&, std::vector<std::string>&);
  };
  // The class of this invocation: `param get` is read-only, `param set` is config, ...
  Class class_of(const Command& c, const std::vector<std::string>& words) const;
  std::string guard(Session& s, const Command& c, std::vector<std::string>& words, bool& ok);
  std::string password_line(Session& s, std::string_view line);
  void audit(const Session& s, std::string_view what);
  std::int64_t now() const;
  const OperatorView* view();

  std::string help(Session&, std::vector<std::string>&);
  std::string version(Session&, std::vector<std::string>&);
  std::string status(Session&, std::vector<std::string>&);
  std::string top(Session&, std::vector<std::string>&);
  std::string sensors(Session&, std::vector<std::string>&);
  std::string map(Session&, std::vector<std::string>&);
  std::string farod(Session&, std::vector<std::string>&);
  std::string param(Session&, std::vector<std::string>&);
  std::string log(Session&, std::vector<std::string>&);
  std::string record(Session&, std::vector<std::string>&);
  std::string estop(Session&, std::vector<std::string>&);
  std::string hold(Session&, std::vector<std::string>&);
  std::string resume(Session&, std::vector<std::string>&);
  std::string goal(Session&, std::vector<std::string>&);
  std::string drive(Session&, std::vector<std::string>&);
  std::string reboot(Session&, std::vector<std::string>&);
  std::string unlock(Session&, std::vector<std::string>&);
  std::string lock(Session&, std::vector<std::string>&);
  std::string exit(Session&, std::vector<std::string>&);

  ShellServices sv_;
  std::vector<Command> commands_;
  UnlockGuard guard_;  // shared by every session: guessing over many sessions gains nothing
  ThreadTop top_;
  bool force_ = false;  // this invocation ended with `force`
};

}  // namespace nearfar::firmware::shell
