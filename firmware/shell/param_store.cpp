#include "firmware/shell/param_store.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>

#include "firmware/shell/command_line.hpp"
#include "nav/core/yaml.hpp"

namespace nearfar::firmware::shell {
namespace {

using Getter = std::function<std::string(const RobotConfig&)>;
struct Entry {
  ParamInfo info;
  Getter get;
};

std::string number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}
std::string ms(std::int64_t ns) {
  return number(static_cast<double>(ns) * 1e-6);
}

const std::vector<Entry>& table() {
  static const std::vector<Entry> t = {
      {{"loop.budget_ms", "milliseconds", "capture-to-command budget; a later command is a stop"},
       [](const RobotConfig& c) { return ms(c.loop.budget_ns); }},
      {{"loop.camera_max_age_ms", "milliseconds", "no newer frame than this: stop"},
       [](const RobotConfig& c) { return ms(c.loop.camera_max_age_ns); }},
      {{"loop.pose_max_age_ms", "milliseconds", "no newer pose than this: stop"},
       [](const RobotConfig& c) { return ms(c.loop.pose_max_age_ns); }},
      {{"loop.supervisor_timeout_ms", "milliseconds", "loop silent this long: drives stopped"},
       [](const RobotConfig& c) { return ms(c.supervisor_timeout_ns); }},
      {{"loop.supervisor_clear_ms", "milliseconds", "healthy this long after a trip: drive again"},
       [](const RobotConfig& c) { return ms(c.supervisor_clear_ns); }},
      {{"nav.plan.max_speed_mps", "number", "the planner's top speed"},
       [](const RobotConfig& c) { return number(c.nav.steering.max_speed_mps); }},
      {{"nav.plan.heuristic_weight", "number", "A* on rays: weight of the distance heuristic"},
       [](const RobotConfig& c) { return number(c.nav.astar.heuristic_weight); }},
      {{"nav.plan.unknown_cost", "number", "A* on rays: cost of unseen cells (0..1)"},
       [](const RobotConfig& c) { return number(c.nav.astar.unknown_cost); }},
      {{"nav.fastod.range_m", "number", "FAST-OD's reach"},
       [](const RobotConfig& c) { return number(c.nav.fastod.range_m); }},
      {{"nav.fastod.obstacle_min_height_m", "number", "shorter than this above ground: drivable"},
       [](const RobotConfig& c) { return number(c.nav.fastod.obstacle_min_height_m); }},
      {{"nav.fastod_width", "integer", "FAST-OD's image width (paper: 160)"},
       [](const RobotConfig& c) { return std::to_string(c.nav.fastod_width); }},
      {{"nav.near.laser_max_age_ms", "milliseconds", "fused/laser: no newer scan: stop"},
       [](const RobotConfig& c) { return ms(c.nav.near.laser_max_age_ns); }},
      {{"nav.near.vfh.max_speed_mps", "number", "fused/laser: VFH+ top speed"},
       [](const RobotConfig& c) { return number(c.nav.near.vfh.max_speed_mps); }},
      {{"nav.farod.trained_params", "text", "far-trained: the warm-up drive's parameters"},
       [](const RobotConfig& c) { return c.nav.farod.trained_params; }},
      {{"nav.farod.learning_rate", "number", "FAR-OD's online SGD rate (paper: 1e-4)"},
       [](const RobotConfig& c) { return number(c.nav.farod.farod.classifier.learning_rate); }},
      {{"nav.farod.weight_decay", "number", "FAR-OD's pull towards its default parameters"},
       [](const RobotConfig& c) { return number(c.nav.farod.farod.classifier.weight_decay); }},
      {{"nav.farod.max_age_s", "number", "an older far map is dropped, not merged"},
       [](const RobotConfig& c) { return number(c.nav.farod.farod.far_map.max_age_s); }},
      {{"nav.farod.window_stride", "integer", "FAR-OD band px between windows (sets its cost)"},
       [](const RobotConfig& c) {
         return std::to_string(c.nav.farod.farod.pyramid.window_stride);
       }},
      {{"nav.farod.picture_every", "integer", "FAR-OD frames between Fig. 7 pictures (0: none)"},
       [](const RobotConfig& c) { return std::to_string(c.nav.farod.picture_every); }},
      {{"devices.camera.fps", "integer", "camera frame rate"},
       [](const RobotConfig& c) { return std::to_string(c.devices.camera.fps); }},
      {{"devices.camera.calibration", "text", "stereo calibration file"},
       [](const RobotConfig& c) { return c.devices.camera.calibration; }},
      {{"devices.laser.path", "text", "the Hokuyo's serial device"},
       [](const RobotConfig& c) { return c.devices.laser.path; }},
      {{"devices.drive.interface", "text", "the drives' CAN interface"},
       [](const RobotConfig& c) { return c.devices.drive.interface; }},
      {{"devices.drive.heartbeat_timeout_ms", "milliseconds", "a drive silent this long: fault"},
       [](const RobotConfig& c) { return ms(c.devices.drive.heartbeat_timeout_ns); }},
      {{"shell.max_jog_s", "number", "longest `drive V W SECONDS`"},
       [](const RobotConfig& c) { return number(static_cast<double>(c.shell.max_jog_ns) * 1e-9); }},
  };
  return t;
}

const Entry* entry(std::string_view name) {
  for (const Entry& e : table())
    if (e.info.name == name) return &e;
  return nullptr;
}

// Dotted names to nested YAML ("a.b: 1", "a.c: 2" -> "a:\n  b: 1\n  c: 2\n").
std::string nested_yaml(const std::map<std::string, std::string>& flat) {
  std::ostringstream out;
  std::vector<std::string> open;  // the sections of the previous key
  for (const auto& [name, value] : flat) {
    std::vector<std::string> parts;
    std::size_t start = 0;
    for (std::size_t dot; (dot = name.find('.', start)) != std::string::npos; start = dot + 1)
      parts.push_back(name.substr(start, dot - start));
    const std::string leaf = name.substr(start);
    std::size_t common = 0;
    while (common < open.size() && common < parts.size() && open[common] == parts[common]) ++common;
    for (std::size_t i = common; i < parts.size(); ++i)
      out << std::string(2 * i, ' ') << parts[i] << ":\n";
    out << std::string(2 * parts.size(), ' ') << leaf << ": " << value << "\n";
    open = parts;
  }
  return out.str();
}

void flatten(const yaml::Node& n, const std::string& prefix,
             std::map<std::string, std::string>& out) {
  if (!n.is_mapping()) {
    // Numbers stay plain scalars; text (and keys this build does not know) stays quoted.
    const Entry* e = entry(prefix);
    if (n.is_scalar())
      out[prefix] = e && e->info.type != "text" ? n.scalar() : yaml::quoted(n.scalar());
    return;
  }
  for (const auto& [k, v] : n.entries()) flatten(v, prefix.empty() ? k : prefix + "." + k, out);
}

}  // namespace

ParamStore::ParamStore(RobotConfig config, std::string overlay_path)
    : config_(std::move(config)), path_(std::move(overlay_path)) {
  if (!path_.empty() && std::filesystem::exists(path_))
    flatten(yaml::load_file(path_), "", overlay_);
}

const std::vector<ParamInfo>& ParamStore::params() const {
  static const std::vector<ParamInfo> infos = [] {
    std::vector<ParamInfo> v;
    for (const Entry& e : table()) v.push_back(e.info);
    return v;
  }();
  return infos;
}

const ParamInfo* ParamStore::find(std::string_view name) const {
  const Entry* e = entry(name);
  return e ? &e->info : nullptr;
}

std::string ParamStore::get(std::string_view name) const {
  const Entry* e = entry(name);
  return e ? e->get(config_) : "";
}

ParamResult ParamStore::set(std::string_view name, std::string_view value) {
  const Entry* e = entry(name);
  if (!e) return {false, "unknown parameter '" + std::string(name) + "' (param list shows them)"};
  std::string scalar;
  if (e->info.type == "text") {
    scalar = yaml::quoted(value);
  } else {
    double v = 0;
    if (!parse_double(value, v))
      return {false, std::string(name) + ": expected a number, got '" + std::string(value) + "'"};
    scalar = std::string(value);
  }
  std::map<std::string, std::string> one{{std::string(name), scalar}};
  try {
    config_ = apply_robot_config(config_, nested_yaml(one), "param set");
  } catch (const std::exception& ex) {
    return {false, ex.what()};
  }
  overlay_[std::string(name)] = scalar;
  unsaved_ = true;
  return {true, std::string(name) + " = " + e->get(config_) +
                    " (not saved; `param save` persists it, it takes effect at the next start)"};
}

std::string ParamStore::overlay_text() const {
  return "# nearfar parameter overlay, written by the diagnostics shell's `param save`;\n"
         "# read by nearfard after its config file (--params).\n" +
         nested_yaml(overlay_);
}

ParamResult ParamStore::save() {
  if (path_.empty()) return {false, "no parameter file (nearfard was started without --params)"};
  const std::string text = overlay_text();
  const std::string tmp = path_ + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0640);
  if (fd < 0) return {false, tmp + ": " + std::strerror(errno)};
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const std::string why = std::strerror(errno);
      ::close(fd);
      return {false, tmp + ": " + why};
    }
    done += static_cast<std::size_t>(n);
  }
  const bool synced = ::fsync(fd) == 0;
  ::close(fd);
  if (!synced || std::rename(tmp.c_str(), path_.c_str()) != 0)
    return {false, path_ + ": " + std::strerror(errno)};
  const std::string dir = std::filesystem::path(path_).parent_path().string();
  if (const int dfd = ::open(dir.empty() ? "." : dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
      dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
  unsaved_ = false;
  return {true, "saved " + std::to_string(overlay_.size()) + " parameter(s) to " + path_ +
                    "; they take effect at the next start (reboot)"};
}

}  // namespace nearfar::firmware::shell
