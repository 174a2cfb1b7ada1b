#pragma once
// The shell's parameters (param list/get/set/save): a curated set of the robot config's keys,
// by their dotted config paths ("loop.budget_ms"). A value is checked by the config reader
// itself (the same ranges and rules, the same messages as a bad file gets), so the shell can
// never hold a value the firmware would refuse at start-up.
//
// Persistence: `param save` writes the values set so far to the parameter overlay file
// (--params, /var/lib/nearfar/params.yaml in the service), which nearfard reads after its
// config file. The admin's /etc/nearfar/nearfar.yaml is never rewritten (comments and layout
// stay theirs) and the service needs no write access to /etc. Values take effect at the next
// start (`reboot`): the running loop's parameters are fixed after start-up, by design of the
// real-time path.
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "firmware/robot_config.hpp"

namespace nearfar::firmware::shell {

struct ParamInfo {
  std::string name;  // dotted config path
  std::string type;  // "number", "integer", "milliseconds", "text", "choice"
  std::string doc;
};

struct ParamResult {
  bool ok = false;
  std::string message;
};

class ParamStore {
 public:
  // `config`: what the firmware runs with (file + overlay). `overlay_path`: "" = param save is
  // refused (no place to persist). Reads the existing overlay's keys so that save keeps them.
  // Throws yaml::Error when the overlay file exists but is unreadable (main reads it first).
  ParamStore(RobotConfig config, std::string overlay_path);

  const std::vector<ParamInfo>& params() const;
  const ParamInfo* find(std::string_view name) const;
  // The current value as text; "" for an unknown name.
  std::string get(std::string_view name) const;
  // Checked through the config reader; on success the store's config holds it and save() will
  // persist it.
  ParamResult set(std::string_view name, std::string_view value);
  // Writes the overlay (atomically: temp file, fsync, rename, fsync of the directory).
  ParamResult save();
  bool unsaved() const { return unsaved_; }
  const std::string& overlay_path() const { return path_; }
  const RobotConfig& config() const { return config_; }
  // The overlay's text as save() would write it.
  std::string overlay_text() const;

 private:
  RobotConfig config_;
  std::string path_;
  std::map<std::string, std::string> overlay_;  // dotted name -> YAML scalar text
  bool unsaved_ = false;
};

}  // namespace nearfar::firmware::shell
