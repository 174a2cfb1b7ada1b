#include "firmware/options.hpp"

#include <charconv>
#include <filesystem>
#include <stdexcept>
#include <string_view>

#include "hal/sim/faults.hpp"

namespace nearfar::firmware {
namespace {

template <class T>
T number(std::string_view opt, std::string_view text) {
  T v{};
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || end != text.data() + text.size())
    throw std::invalid_argument(std::string(opt) + ": expected a number, got '" +
                                std::string(text) + "'");
  return v;
}

}  // namespace

std::string usage() {
  return "usage: nearfard [--hal sim|mixed|linux|replay] [--log DIR] [--goal X,Y] [--world "
         "NAME|FILE] [--mode "
         "fast|far|far-trained|fused|laser|route]\n"
         "                [--config FILE] [--record DIR] [--stall AT+DURATION]\n"
         "                [--script FILE] [--seed S] [--runs N] [--realtime] [--max-time SECONDS]\n"
         "                [--out DIR] [--dump N] [--fault "
         "DEVICE:KIND@START[+DURATION][,p=P][,x=M]]...\n"
         "  --hal sim     the simulated robot (hal/sim); --hal replay --log DIR: a recording\n"
         "  --hal mixed   the simulated robot, but the laser through the SCIP 2.0 driver from a\n"
         "                URG-04LX emulator on a pty and the wheels through the CiA 402 master\n"
         "                to two drive emulators on a CAN bus (--out DIR: DIR/can_SEED.log)\n"
         "  --hal linux   the real robot: the devices of the config's devices: section; drives\n"
         "                to --goal X,Y (metres, x ahead and y left of where it starts)\n"
         "  --mode fast   FAST-OD, vehicle and global maps, ray casting + A* on rays (default)\n"
         "  --mode far    FAST-OD plus FAR-OD, the long-range vision learned online, from the\n"
         "                trainer's default parameters (the paper's mode 2)\n"
         "  --mode far-trained  FAR-OD from a warm-up drive's parameters (mode 3): loaded from\n"
         "                nav.farod.trained_params or --farod-params FILE; refuses to start\n"
         "                without them\n"
         "  --save-params FILE  far, far-trained: write the classifier's parameters at the end\n"
         "  --farod-params FILE far-trained: the parameters to start from\n"
         "  --mode fused  FAST-OD plus the laser + stereo occupancy grid and VFH+ (Kumar et al.)\n"
         "  --mode laser  the laser's map alone with VFH+, for comparison\n"
         "  --mode route  drive the world's reference route by pure pursuit on the pose source\n"
         "  --record DIR  record every run's sensor inputs under DIR/seed_S\n"
         "  --script FILE drive timed wheel commands instead: lines 'LEFT_MPS RIGHT_MPS SECONDS'\n"
         "  --realtime    pace the simulation to the wall clock (default: lockstep, "
         "deterministic)\n"
         "  --dump N      write the first N frames, calib.yaml and overview.png to --out, then "
         "stop\n"
         "  --fault       inject a device fault, e.g. camera:freeze@10+2, drive:fault@20\n"
         "  --serve       run as the service: until SIGTERM (holding at the goal), READY=1 and\n"
         "                WATCHDOG=1 to systemd; needs --realtime or --hal linux\n"
         "  --shell-pty   serve the diagnostics shell on a new pty (its path is printed)\n"
         "  --shell-serial DEV  ... on a serial device (baud: shell.serial_baud)\n"
         "  --shell-socket PATH ... on a Unix stream socket\n"
         "  --params FILE the parameter overlay: read after --config, written by `param save`\n"
         "  --record-root DIR  where the shell's `record start` writes its logs\n";
}

Options parse_options(int argc, const char* const* argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string_view a = argv[i];
    auto value = [&]() -> std::string_view {
      if (i + 1 >= argc) throw std::invalid_argument(std::string(a) + ": needs a value");
      return argv[++i];
    };
    if (a == "--help" || a == "-h")
      o.help = true;
    else if (a == "--hal")
      o.hal = value();
    else if (a == "--mode")
      o.mode = value();
    else if (a == "--world")
      o.world = value();
    else if (a == "--config")
      o.config = value();
    else if (a == "--script")
      o.script = value();
    else if (a == "--out")
      o.out = value();
    else if (a == "--seed")
      o.seed = number<std::uint64_t>(a, value());
    else if (a == "--runs")
      o.runs = number<int>(a, value());
    else if (a == "--realtime")
      o.realtime = true;
    else if (a == "--max-time")
      o.max_time_s = number<double>(a, value());
    else if (a == "--dump")
      o.dump = number<int>(a, value());
    else if (a == "--fault")
      o.faults.push_back(sim::parse_fault_arg(value()));
    else if (a == "--log")
      o.log = value();
    else if (a == "--goal") {
      const std::string_view v = value();
      const auto comma = v.find(',');
      if (comma == std::string_view::npos)
        throw std::invalid_argument("--goal: expected X,Y in metres, e.g. 30,0");
      o.goal_x = number<double>(a, v.substr(0, comma));
      o.goal_y = number<double>(a, v.substr(comma + 1));
      o.has_goal = true;
    } else if (a == "--record")
      o.record = value();
    else if (a == "--serve")
      o.serve = true;
    else if (a == "--shell-pty")
      o.shell_pty = true;
    else if (a == "--shell-serial")
      o.shell_serial = value();
    else if (a == "--shell-socket")
      o.shell_socket = value();
    else if (a == "--params")
      o.params = value();
    else if (a == "--record-root")
      o.record_root = value();
    else if (a == "--save-params")
      o.save_params = value();
    else if (a == "--farod-params")
      o.farod_params = value();
    else if (a == "--stall") {
      const std::string_view v = value();
      const auto plus = v.find('+');
      if (plus == std::string_view::npos)
        throw std::invalid_argument("--stall: expected AT+DURATION in seconds, e.g. 10+0.5");
      o.stall_at_s = number<double>(a, v.substr(0, plus));
      o.stall_s = number<double>(a, v.substr(plus + 1));
    } else
      throw std::invalid_argument("unknown option '" + std::string(a) + "'");
  }
  if (o.hal != "sim" && o.hal != "replay" && o.hal != "mixed" && o.hal != "linux")
    throw std::invalid_argument("--hal " + o.hal + ": unknown (sim, mixed, linux, replay)");
  if (o.hal == "linux" &&
      ((!o.has_goal && !o.serve) || o.mode == "route" || o.runs != 1 || o.realtime))
    throw std::invalid_argument(
        "--hal linux drives the real robot once, in real time, to --goal X,Y (metres from where "
        "it starts), or with --serve waits for goals from the shell, in mode fast, fused or "
        "laser");
  if (o.serve && ((o.hal != "linux" && !o.realtime) || o.runs != 1 || o.hal == "replay" ||
                  o.mode == "route" || o.dump > 0 || !o.script.empty()))
    throw std::invalid_argument(
        "--serve runs one drive in real time (--realtime, or --hal linux) with the perception "
        "modes, until SIGTERM");
  const bool shell = o.shell_pty || !o.shell_serial.empty() || !o.shell_socket.empty();
  if (shell &&
      (o.hal == "replay" || o.mode == "route" || o.dump > 0 || !o.script.empty() || o.runs != 1))
    throw std::invalid_argument("--shell-*: the shell serves one drive (fast, fused or laser)");
  if (o.hal == "mixed" && (o.mode == "route" || !o.script.empty() || o.dump > 0))
    throw std::invalid_argument(
        "--hal mixed runs the perception modes (fast, fused, laser), not route/--script/--dump");
  if (o.hal == "replay" && o.log.empty())
    throw std::invalid_argument("--hal replay needs --log DIR");
  if (o.mode != "route" && o.mode != "fast" && o.mode != "fused" && o.mode != "laser" &&
      o.mode != "far" && o.mode != "far-trained")
    throw std::invalid_argument("--mode " + o.mode +
                                ": unknown (fast, far, far-trained, fused, laser, route)");
  const bool far = o.mode == "far" || o.mode == "far-trained";
  if (!o.save_params.empty() && !far)
    throw std::invalid_argument("--save-params: only in --mode far or far-trained");
  if (!o.farod_params.empty() && o.mode != "far-trained")
    throw std::invalid_argument("--farod-params: only in --mode far-trained");
  if (far && (o.dump > 0 || !o.script.empty()))
    throw std::invalid_argument("--mode " + o.mode + ": not with --dump or --script");
  if (o.runs < 1 || o.runs > 1000) throw std::invalid_argument("--runs: must be 1..1000");
  if (!(o.max_time_s > 0)) throw std::invalid_argument("--max-time: must be > 0");
  if (o.dump < 0) throw std::invalid_argument("--dump: must be >= 0");
  if (o.dump > 0 && o.out.empty()) throw std::invalid_argument("--dump needs --out DIR");
  // Before the run, not when its pictures are written at the end.
  std::error_code ec;
  if (!o.out.empty() && std::filesystem::exists(o.out, ec) &&
      !std::filesystem::is_directory(o.out, ec))
    throw std::invalid_argument("--out " + o.out + ": exists and is not a directory");
  return o;
}

}  // namespace nearfar::firmware
