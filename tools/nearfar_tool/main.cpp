// nearfar-tool: offline helpers around the firmware's stages, and the CAN set-up that
// nearfar-can.service runs. Exit codes: 0 ok, 2 bad input (can-up: 1 = the link failed).
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

#include "tools/nearfar_tool/commands.hpp"

namespace nearfar::tool {

Args::Args(int argc, char** argv, int first) {
  for (int i = first; i < argc; ++i) {
    const std::string k = argv[i];
    if (k.rfind("--", 0) != 0) throw UsageError("unexpected argument '" + k + "'");
    if (i + 1 >= argc) throw UsageError(k + ": needs a value");
    values_[k] = argv[++i];
  }
}

std::string Args::get(const std::string& key) const {
  const auto it = values_.find(key);
  if (it == values_.end()) throw UsageError("missing " + key);
  return it->second;
}

std::string Args::get_or(const std::string& key, const std::string& fallback) const {
  const auto it = values_.find(key);
  return it == values_.end() ? fallback : it->second;
}

double Args::number_or(const std::string& key, double fallback) const {
  const auto it = values_.find(key);
  if (it == values_.end()) return fallback;
  char* end = nullptr;
  const double v = std::strtod(it->second.c_str(), &end);
  if (end == it->second.c_str() || *end) throw UsageError(key + ": expected a number");
  return v;
}

}  // namespace nearfar::tool

int main(int argc, char** argv) {
  const char* usage =
      "usage: nearfar-tool stereo --left L.png --right R.png --calib C.yaml [--calib-right "
      "R.yaml]\n"
      "                           --out DIR [--algorithm rt_bm|bm|sgbm] [--width W]\n"
      "                           [--camera-height M] [--camera-pitch DEG] [--num-disparities N]\n"
      "  C.yaml: nearfar calib.yaml, an OpenCV stereoCalibrate file (M1 D1 M2 D2 R T), or with\n"
      "  --calib-right, a pair of ROS camera_info files.\n"
      "       nearfar-tool scip-decode FILE\n"
      "  FILE: raw bytes a Hokuyo URG sent to the host; prints one JSON line per SCIP 2.0 reply.\n"
      "       nearfar-tool can-up --config nearfar.yaml [--interface IF]\n"
      "  sets devices.drive.bitrate and restart_ms on the CAN interface (default\n"
      "  devices.drive.interface) and brings it up; needs CAP_NET_ADMIN. Exit 1: the link could\n"
      "  not be configured; 2: bad configuration.\n"
      "       nearfar-tool hash-password\n"
      "  reads a password (twice, not echoed) and prints the crypt(5) hash for the config's\n"
      "  shell.password_hash.\n"
      "       nearfar-tool farod-extract LOGDIR OUTDIR [--every N] [--config FILE] [--width W]\n"
      "  replays a log (nearfard --record), labels the FAR-OD pyramid windows of every Nth frame\n"
      "  (default 2) by stereo as the firmware does, and writes the training shard\n"
      "  OUTDIR/{windows,labels}.npy + meta.json for tools/farod_train. --config: the robot\n"
      "  configuration whose stereo parameters to use (default: the built-in ones); --width:\n"
      "  FAR-OD's image width (nav.farod.width, 320).\n";
  if (argc < 2 || std::string(argv[1]) == "--help") {
    std::fputs(usage, argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  try {
    const std::string cmd = argv[1];
    if (cmd == "scip-decode") {  // a positional FILE, which Args does not take
      if (argc != 3) throw nearfar::tool::UsageError("scip-decode takes exactly one FILE");
      return nearfar::tool::scip_decode_command(argv[2]);
    }
    if (cmd == "hash-password") {
      if (argc != 2) throw nearfar::tool::UsageError("hash-password takes no arguments");
      return nearfar::tool::hash_password_command();
    }
    if (cmd == "farod-extract") {  // two positionals, then options
      if (argc < 4 || std::string(argv[2]).rfind("--", 0) == 0 ||
          std::string(argv[3]).rfind("--", 0) == 0)
        throw nearfar::tool::UsageError("farod-extract takes LOGDIR OUTDIR before its options");
      return nearfar::tool::farod_extract_command(argv[2], argv[3],
                                                  nearfar::tool::Args(argc, argv, 4));
    }
    const nearfar::tool::Args args(argc, argv, 2);
    if (cmd == "stereo") return nearfar::tool::stereo_command(args);
    if (cmd == "can-up") return nearfar::tool::can_up_command(args);
    throw nearfar::tool::UsageError("unknown command '" + cmd + "'");
  } catch (const nearfar::tool::UsageError& e) {
    std::fprintf(stderr, "nearfar-tool: %s\n%s", e.what(), usage);
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "nearfar-tool: %s\n", e.what());
    return 2;
  }
}
