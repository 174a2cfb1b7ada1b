#include "firmware/shell/shell.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "firmware/shell/command_line.hpp"
#include "firmware/shell/map_view.hpp"
#include "firmware/shell/shell_reports.hpp"
#include "hal/clock.hpp"

namespace nearfar::firmware::shell {
namespace {

std::string crlf(std::string_view text) {
  std::string out;
  out.reserve(text.size() + text.size() / 16);
  for (const char c : text) {
    if (c == '\n') out += '\r';
    out += c;
  }
  return out;
}

bool number_in(std::string_view word, double lo, double hi, double& out) {
  return parse_double(word, out) && out >= lo && out <= hi;
}

constexpr const char* kNoView = "the control loop has not published anything yet\n";

}  // namespace

Session::Session(std::string origin_name) : origin(std::move(origin_name)) {}

Shell::Shell(ShellServices services) : sv_(std::move(services)) {
  if (!sv_.link || !sv_.params || !sv_.log)
    throw std::invalid_argument("Shell: link, params and log are required");
  using C = Class;
  commands_ = {
      {"help", "help [COMMAND]", "list the commands, or one command's help", C::read, &Shell::help},
      {"version", "version", "firmware version and build", C::read, &Shell::version},
      {"status", "status", "mode, autonomy, loop health, pose, every device's health, faults",
       C::read, &Shell::status},
      {"top", "top", "CPU per thread since the last top, and the loop's per-stage latency", C::read,
       &Shell::top},
      {"sensors", "sensors", "camera fps and pair skew, laser rate and errors, drive/CAN state",
       C::read, &Shell::sensors},
      {"map", "map", "the vehicle map around the robot with the chosen direction", C::read,
       &Shell::map},
      {"farod", "farod", "FAR-OD: frames, error rate, ring-buffer fill", C::read, &Shell::farod},
      {"param", "param list | get NAME | set NAME VALUE | save",
       "parameters (config keys); set and save need unlock; values apply at the next start",
       C::config, &Shell::param},
      {"log", "log tail [N] | level [error|warning|notice|info|debug]",
       "the firmware's log; changing the level needs unlock", C::config, &Shell::log},
      {"record", "record start | stop | status",
       "record the sensor inputs (replayable with --hal replay); start/stop need unlock", C::config,
       &Shell::record},
      {"estop", "estop | estop clear [force]",
       "quick-stop the drives now (anyone may); clearing needs unlock and leaves hold", C::read,
       &Shell::estop},
      {"hold", "hold", "stop driving, drives stay enabled (anyone may)", C::read, &Shell::hold},
      {"resume", "resume", "give the drives back to autonomy", C::actuation, &Shell::resume},
      {"goal", "goal X Y", "drive autonomously to X, Y (m, odometry frame: x ahead at start)",
       C::actuation, &Shell::goal},
      {"drive", "drive V W [SECONDS] [force]",
       "jog: V m/s forward, W rad/s left, for SECONDS (default 1), then hold", C::actuation,
       &Shell::drive},
      {"reboot", "reboot [force]", "restart the firmware (systemd starts it again)", C::actuation,
       &Shell::reboot},
      {"unlock", "unlock", "ask for the password; unlocks config and actuation commands", C::read,
       &Shell::unlock},
      {"lock", "lock", "lock this session again", C::read, &Shell::lock},
      {"exit", "exit", "end this session", C::read, &Shell::exit},
  };
}

std::vector<std::string> Shell::command_names() const {
  std::vector<std::string> names;
  for (const Command& c : commands_) names.push_back(c.name);
  return names;
}

std::int64_t Shell::now() const {
  return sv_.wall_now ? sv_.wall_now() : hal::wall_ns();
}

const OperatorView* Shell::view() {
  return sv_.link->fetch() ? &sv_.link->view() : nullptr;
}

void Shell::audit(const Session& s, std::string_view what) {
  sv_.log->write(service::Level::notice, "shell " + s.origin, what);
}

std::string Shell::open(Session& s) {
  s.editor.set_completions(command_names());
  s.editor.set_prompt("nearfar> ");
  s.last_activity_ns = now();
  return crlf("nearfar diagnostics shell (" + sv_.version + ", hal " + sv_.hal +
              "). `help` lists the commands.\n") +
         s.editor.prompt_text();
}

std::string Shell::receive(Session& s, std::string_view bytes) {
  std::string out;
  std::vector<LineResult> lines;
  std::vector<std::string> none;
  // One line at a time, so that each command's output comes before the next pasted line's echo.
  while (!bytes.empty() && !s.closed) {
    lines.clear();
    bytes.remove_prefix(s.editor.feed_until_event(bytes, out, lines));
    for (const LineResult& r : lines) {
      std::string reply;
      if (r.event == LineEvent::line)
        reply = execute(s, r.text);
      else if (r.event == LineEvent::rejected)
        reply = (s.awaiting_password ? password_line(s, "") : "") + "error: " + r.why + "\n";
      else if (r.event == LineEvent::end_of_input)
        reply = exit(s, none);
      else
        s.awaiting_password = false;  // ^C
      if (s.closed) {
        out += crlf(reply);
        return out;
      }
      // The editor has drawn the next prompt already: the reply goes above it, and a password
      // prompt replaces it.
      s.editor.set_prompt(s.awaiting_password ? "password: " : "nearfar> ");
      s.editor.set_secret(s.awaiting_password);
      s.editor.print_above(reply, out);
    }
  }
  return out;
}

std::string Shell::password_line(Session& s, std::string_view line) {
  s.awaiting_password = false;
  const std::int64_t t = now();
  if (!guard_.allowed(t)) {
    guard_.record(false, t);
    audit(s, "unlock refused: locked out after repeated failures");
    return "refused: too many failed unlocks; try again in " +
           std::to_string((guard_.locked_until_ns() - t) / 1'000'000'000 + 1) + " s\n";
  }
  const bool ok = verify_password(line, sv_.config.password_hash);
  guard_.record(ok, t);
  audit(s, ok ? "unlocked" : "unlock failed: wrong password");
  if (!ok) return "refused: wrong password\n";
  s.unlocked = true;
  s.last_activity_ns = t;  // the time spent typing it is not idle time
  return "unlocked: config and actuation commands are available (`lock` to lock again)\n";
}

std::string Shell::execute(Session& s, std::string_view line) {
  if (s.awaiting_password) return password_line(s, line);
  const std::int64_t t = now();
  if (s.unlocked && t - s.last_activity_ns > sv_.config.unlock_timeout_ns) {
    s.unlocked = false;
    audit(s, "locked: idle");
  }
  s.last_activity_ns = t;
  CommandLine cl = split_command_line(line);
  if (!cl.ok()) return "error: " + cl.error + "\n";
  if (cl.words.empty()) return "";
  for (const Command& c : commands_) {
    if (c.name != cl.words[0]) continue;
    bool ok = false;
    std::string refusal = guard(s, c, cl.words, ok);
    if (!ok) return refusal;
    return (this->*c.run)(s, cl.words);
  }
  return "unknown command '" + cl.words[0] + "' (`help` lists the commands)\n";
}

Shell::Class Shell::class_of(const Command& c, const std::vector<std::string>& w) const {
  const std::string sub = w.size() > 1 ? w[1] : "";
  if (c.name == "param") return sub == "set" || sub == "save" ? Class::config : Class::read;
  if (c.name == "log") return sub == "level" && w.size() > 2 ? Class::config : Class::read;
  if (c.name == "record") return sub == "start" || sub == "stop" ? Class::config : Class::read;
  if (c.name == "estop") return sub == "clear" ? Class::actuation : Class::read;
  return c.cls;
}

std::string Shell::guard(Session& s, const Command& c, std::vector<std::string>& w, bool& ok) {
  const Class cls = class_of(c, w);
  force_ = false;
  if (cls == Class::actuation && w.size() > 1 && w.back() == "force") {
    force_ = true;
    w.pop_back();
  }
  ok = true;
  if (cls == Class::read) return "";
  ok = false;
  if (!s.unlocked) {
    audit(s, "refused (locked): " + w[0]);
    return "refused: `" + w[0] + (w.size() > 1 ? " " + w[1] : "") + "` needs `unlock` first\n";
  }
  if (cls == Class::actuation && c.name != "resume" && c.name != "goal" && !force_) {
    const OperatorView* v = view();
    if (v && v->autonomy == Autonomy::autonomous && v->drive_state == hal::DriveState::enabled) {
      audit(s, "refused (autonomy driving): " + w[0]);
      return "refused: autonomy has the drives enabled; `hold` first, or end the line with "
             "`force`\n";
    }
  }
  ok = true;
  return "";
}

std::string Shell::help(Session&, std::vector<std::string>& w) {
  std::string out;
  for (const Command& c : commands_) {
    if (w.size() > 1 && c.name != w[1]) continue;
    char line[256];
    std::snprintf(line, sizeof line, w.size() > 1 ? "%s\n  %s\n" : "  %-44s %s\n", c.usage.c_str(),
                  c.help.c_str());
    out += line;
  }
  if (out.empty()) return "no command '" + w[1] + "'\n";
  if (w.size() == 1)
    out += "Line editing: arrows, ^A ^E ^U ^K ^W, history with up/down, Tab completes.\n";
  return out;
}

std::string Shell::version(Session&, std::vector<std::string>&) {
  return "nearfard " + sv_.version + " (C++20, " + std::string(__DATE__) + ")\n";
}

std::string Shell::status(Session&, std::vector<std::string>&) {
  const OperatorView* v = view();
  if (!v) return kNoView;
  return status_text(*v, {sv_.version, sv_.hal, sv_.record.status ? sv_.record.status() : "off"});
}

std::string Shell::top(Session&, std::vector<std::string>&) {
  std::string out = format_top(top_.update(now()));
  if (const OperatorView* v = view()) out += latency_text(*v);
  return out;
}

std::string Shell::sensors(Session&, std::vector<std::string>&) {
  const OperatorView* v = view();
  if (!v) return kNoView;
  return sensors_text(*v, sv_.driver_counters ? sv_.driver_counters() : "");
}

std::string Shell::map(Session&, std::vector<std::string>&) {
  const OperatorView* v = view();
  if (!v) return kNoView;
  return render_map_text(v->map);
}

std::string Shell::farod(Session&, std::vector<std::string>&) {
  if (sv_.farod) return sv_.farod();
  const OperatorView* v = view();
  if (!v) return std::string("FAR-OD: ") + kNoView;
  return farod_text(*v);
}

std::string Shell::param(Session& s, std::vector<std::string>& w) {
  ParamStore& p = *sv_.params;
  const std::string sub = w.size() > 1 ? w[1] : "list";
  if (sub == "list" && w.size() <= 2) {
    std::string out;
    for (const ParamInfo& i : p.params()) {
      char line[320];
      std::snprintf(line, sizeof line, "  %-36s %-14s %-12s %s\n", i.name.c_str(),
                    p.get(i.name).c_str(), i.type.c_str(), i.doc.c_str());
      out += line;
    }
    return out + (p.unsaved() ? "(unsaved changes: `param save`)\n" : "");
  }
  if (sub == "get" && w.size() == 3) {
    if (!p.find(w[2])) return "unknown parameter '" + w[2] + "'\n";
    return w[2] + " = " + p.get(w[2]) + "\n";
  }
  if (sub == "set" && w.size() == 4) {
    const ParamResult r = p.set(w[2], w[3]);
    audit(s, "param set " + w[2] + " " + w[3] + (r.ok ? ": accepted" : ": refused"));
    return (r.ok ? "" : "refused: ") + r.message + "\n";
  }
  if (sub == "save" && w.size() == 2) {
    const ParamResult r = p.save();
    audit(s, "param save: " + r.message);
    return (r.ok ? "" : "failed: ") + r.message + "\n";
  }
  return "usage: param list | get NAME | set NAME VALUE | save\n";
}

std::string Shell::log(Session& s, std::vector<std::string>& w) {
  service::Log& l = *sv_.log;
  if (w.size() >= 2 && w[1] == "level") {
    if (w.size() == 2) return "log level: " + std::string(service::level_name(l.level())) + "\n";
    service::Level lv{};
    if (w.size() != 3 || !service::parse_level(w[2], lv))
      return "usage: log level [error|warning|notice|info|debug]\n";
    l.set_level(lv);
    audit(s, "log level " + w[2]);
    return "log level: " + w[2] + "\n";
  }
  long long n = 20;
  if (w.size() > 3 || (w.size() >= 2 && w[1] != "tail") ||
      (w.size() == 3 && (!parse_int(w[2], n) || n < 1 || n > 500)))
    return "usage: log tail [N (1..500)] | level [LEVEL]\n";
  std::string out;
  for (const service::LogEntry& e : l.tail(static_cast<std::size_t>(n))) {
    char head[64];
    std::snprintf(head, sizeof head, "%10.3f %-7s ", static_cast<double>(e.mono_ns) * 1e-9,
                  std::string(service::level_name(e.level)).c_str());
    out += head + e.origin + ": " + e.text + "\n";
  }
  return out.empty() ? "(log empty)\n" : out;
}

std::string Shell::record(Session& s, std::vector<std::string>& w) {
  const std::string sub = w.size() > 1 ? w[1] : "status";
  if (!sv_.record.start) return "recording is not available on this backend\n";
  std::string msg;
  if (sub == "status" && w.size() <= 2) return "recording: " + sv_.record.status() + "\n";
  if ((sub != "start" && sub != "stop") || w.size() != 2)
    return "usage: record start|stop|status\n";
  const bool ok = sub == "start" ? sv_.record.start(msg) : sv_.record.stop(msg);
  audit(s, "record " + sub + ": " + msg);
  return (ok ? "" : "refused: ") + msg + "\n";
}

std::string Shell::estop(Session& s, std::vector<std::string>& w) {
  // Anything but `estop clear` stops: a safety command does not fail on a stray word.
  if (w.size() == 1 || w[1] != "clear") {
    sv_.link->estop(hal::wall_ns());
    audit(s, "ESTOP");
    return std::string("ESTOP: drives quick-stopped; the loop commands zero until `estop clear`") +
           (w.size() > 1 ? " (ignored: " + w[1] + ")" : "") + "\n";
  }
  if (w.size() != 2) return "usage: estop | estop clear [force]\n";
  const OperatorView* v = view();
  if (v && v->autonomy != Autonomy::estop) return "not in estop\n";
  sv_.link->send({OperatorCommand::Kind::clear_estop, 0, 0, 0, now()});
  audit(s, "estop clear");
  return "estop cleared: holding (drives enabled, commanded zero); `resume` or `goal` to drive\n";
}

std::string Shell::hold(Session& s, std::vector<std::string>&) {
  sv_.link->send({OperatorCommand::Kind::hold, 0, 0, 0, now()});
  audit(s, "hold");
  return "holding: commanded zero, drives enabled\n";
}

std::string Shell::resume(Session& s, std::vector<std::string>&) {
  const OperatorView* v = view();
  if (v && v->autonomy == Autonomy::estop) return "refused: in estop (`estop clear` first)\n";
  sv_.link->send({OperatorCommand::Kind::resume, 0, 0, 0, now()});
  audit(s, "resume");
  return "autonomy resumed\n";
}

std::string Shell::goal(Session& s, std::vector<std::string>& w) {
  double x = 0, y = 0;
  if (w.size() != 3 || !number_in(w[1], -1e5, 1e5, x) || !number_in(w[2], -1e5, 1e5, y))
    return "usage: goal X Y (metres, |X|, |Y| <= 100000)\n";
  const OperatorView* v = view();
  if (v && v->autonomy == Autonomy::estop) return "refused: in estop (`estop clear` first)\n";
  sv_.link->send({OperatorCommand::Kind::goal, x, y, 0, now()});
  audit(s, "goal " + w[1] + " " + w[2]);
  return "driving to " + w[1] + ", " + w[2] + "\n";
}

std::string Shell::drive(Session& s, std::vector<std::string>& w) {
  double v = 0, om = 0, secs = 1.0;
  const double max_s = static_cast<double>(sv_.config.max_jog_ns) * 1e-9;
  if (w.size() < 3 || w.size() > 4 || !number_in(w[1], -2.0, 2.0, v) ||
      !number_in(w[2], -3.0, 3.0, om) || (w.size() == 4 && !number_in(w[3], 0.05, max_s, secs))) {
    char usage[160];
    std::snprintf(usage, sizeof usage,
                  "usage: drive V W [SECONDS] [force]: |V| <= 2 m/s, |W| <= 3 rad/s, "
                  "0.05 <= SECONDS <= %g\n",
                  max_s);
    return usage;
  }
  const OperatorView* view_now = view();
  if (view_now && view_now->autonomy == Autonomy::estop)
    return "refused: in estop (`estop clear` first)\n";
  OperatorCommand c{OperatorCommand::Kind::jog, v, om, static_cast<std::int64_t>(secs * 1e9),
                    now()};
  if (!sv_.link->send(c)) return "refused: the loop's command queue is full\n";
  audit(s, "drive " + w[1] + " " + w[2] + (force_ ? " force" : "") + ": accepted");
  char out[128];
  std::snprintf(out, sizeof out, "jogging %.2f m/s, %.2f rad/s for %.2f s, then hold\n", v, om,
                secs);
  return out;
}

std::string Shell::reboot(Session& s, std::vector<std::string>&) {
  if (!sv_.reboot) return "reboot is not available here\n";
  audit(s, std::string("reboot") + (force_ ? " force" : ""));
  sv_.reboot();
  return "rebooting: drives stopping, recordings flushed; the service restarts\n";
}

std::string Shell::unlock(Session& s, std::vector<std::string>& w) {
  if (w.size() != 1) return "usage: unlock (the password is asked for, never typed inline)\n";
  if (sv_.config.password_hash.empty())
    return "refused: no shell.password_hash in the config (nearfar-tool hash-password makes "
           "one); this shell is read-only\n";
  if (s.unlocked) return "already unlocked\n";
  s.awaiting_password = true;
  return "";
}

std::string Shell::lock(Session& s, std::vector<std::string>&) {
  if (s.unlocked) audit(s, "locked");
  s.unlocked = false;
  return "locked\n";
}

std::string Shell::exit(Session& s, std::vector<std::string>&) {
  if (s.unlocked) audit(s, "locked: session ended");
  s.unlocked = false;
  s.closed = true;
  return "bye\n";
}

}  // namespace nearfar::firmware::shell
