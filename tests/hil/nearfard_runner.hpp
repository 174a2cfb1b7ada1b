#pragma once
// Running the nearfard binary from a HIL test: its exit code and output, the files it writes.
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace nearfar_hil {

namespace fs = std::filesystem;

struct Result {
  int exit_code = -1;
  std::string output;  // stdout + stderr
};

inline Result run(const std::string& args) {
  const std::string cmd = std::string(NEARFARD_PATH) + " " + args + " 2>&1";
  Result r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  while (std::fgets(buf, sizeof buf, p)) r.output += buf;
  const int st = pclose(p);
  r.exit_code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

inline std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

inline fs::path temp_dir(const std::string& name) {
  const fs::path d =
      fs::temp_directory_path() / ("nearfar_hil_" + name + "_" + std::to_string(getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// The shipped configuration with the supervisor's timeout raised: the sanitised build computes
// several times slower than release, and the tests judge stalls, not the sanitiser.
inline fs::path sanitiser_config(const fs::path& dir) {
  std::string cfg = slurp(fs::path(NEARFAR_SOURCE_DIR) / "firmware/config/nearfar.yaml");
  cfg.replace(cfg.find("supervisor_timeout_ms: 100"), 26, "supervisor_timeout_ms: 900");
  const fs::path p = dir / "robot.yaml";
  std::ofstream(p) << cfg;
  return p;
}

inline double json_number(const std::string& js, const std::string& key) {
  const auto pos = js.find("\"" + key + "\": ");
  if (pos == std::string::npos) return NAN;
  return std::stod(js.substr(pos + key.size() + 4));
}

}  // namespace nearfar_hil
