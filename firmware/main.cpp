// nearfard: the nearfar firmware daemon, and the only composition root: it reads the
// configuration, builds the HAL backend and runs the drive. Exit codes: 0 ok, 1 a run failed
// at run time, 2 bad input (options, config, world file).
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>

#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>

#include "firmware/fast_drive.hpp"
#include "firmware/linux_run.hpp"
#include "firmware/mixed_devices.hpp"
#include "firmware/operator_side.hpp"
#include "firmware/options.hpp"
#include "firmware/replay_run.hpp"
#include "firmware/report.hpp"
#include "firmware/robot_config.hpp"
#include "firmware/rt/threads.hpp"
#include "firmware/scripted_drive.hpp"
#include "hal/sim/overview.hpp"
#include "nav/core/yaml.hpp"

using namespace nearfar;

namespace {

// --dump: frames, depth and calibration as a user would feed them to stereo tools.
void install_dump(sim::SimRobot& robot, const firmware::Options& o) {
  const std::string dir = o.out + "/frames";
  std::filesystem::create_directories(dir);
  write_calibration(robot.camera().calibration(), o.out + "/calib.yaml");
  const int limit = o.dump;
  robot.set_frame_tap(
      [dir, limit](std::uint64_t i, const cv::Mat& l, const cv::Mat& r, const cv::Mat& depth) {
        if (i >= static_cast<std::uint64_t>(limit)) return;
        char base[64];
        std::snprintf(base, sizeof base, "/%06llu_", static_cast<unsigned long long>(i));
        const bool ok = cv::imwrite(dir + base + "left.png", l) &&
                        cv::imwrite(dir + base + "right.png", r) &&
                        cv::imwrite(dir + base + "depth_mm.png", depth);
        if (!ok) throw std::runtime_error(dir + ": cannot write frame " + std::to_string(i));
      });
}

}  // namespace

int main(int argc, char** argv) {
  firmware::Options opt;
  firmware::RobotConfig config;
  sim::World world;
  std::string world_file;
  std::vector<firmware::ScriptStep> script;
  try {
    opt = firmware::parse_options(argc, argv);
    if (opt.help) {
      std::fputs(firmware::usage().c_str(), stdout);
      return 0;
    }
    config = firmware::apply_robot_config_file(firmware::load_robot_config(opt.config), opt.params);
    // The paper's modes 2 and 3: FAR-OD next to FAST-OD. Its files are checked here, so that a
    // missing model or warm-up is bad input (exit 2), never a run that quietly drives without.
    firmware::FarodConfig& far = config.nav.farod;
    far.mode = opt.mode == "far"           ? firmware::FarodMode::untrained
               : opt.mode == "far-trained" ? firmware::FarodMode::trained
                                           : firmware::FarodMode::off;
    if (!opt.farod_params.empty()) far.trained_params = opt.farod_params;
    far.save_params = opt.save_params;
    try {
      firmware::check_farod_files(far);
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(e.what());  // a file's fault, not the command line's: no usage
    }
    if (opt.hal == "replay") return firmware::replay_main(opt, config);
    if (opt.hal == "linux") {
      rt::lock_memory();
      cv::setNumThreads(0);
      return firmware::linux_main(opt, config);
    }
    world_file = sim::resolve_world(opt.world);
    world = sim::load_world(world_file);
    if (!opt.script.empty()) script = firmware::load_script(opt.script);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "nearfard: %s\n", e.what());
    if (dynamic_cast<const std::invalid_argument*>(&e))
      std::fputs(firmware::usage().c_str(), stderr);
    return 2;
  }
  try {
    rt::lock_memory();
    // OpenCV's own worker pool would run at a priority nobody chose and allocate per call: the
    // firmware's threads are the ones in firmware/rt/threads.hpp, so OpenCV runs inline.
    cv::setNumThreads(0);
    std::vector<firmware::RunResult> runs;
    std::vector<firmware::FarodSummary> far_runs;
    for (int i = 0; i < opt.runs; ++i) {
      sim::SimRobotParams p = config.sim;
      p.seed = opt.seed + static_cast<std::uint64_t>(i);
      p.realtime = opt.realtime;
      p.faults = opt.faults;
      if (opt.hal == "mixed") p.wire = firmware::mixed_wire_params(config);
      auto robot = sim::make_sim_robot(world, p);
      // This run's FAR-OD: its pictures, and where its worker leaves the summary when it stops.
      firmware::RobotConfig run_config = config;
      run_config.nav.farod.seed = p.seed;
      run_config.nav.farod.pictures_dir = opt.out;
      run_config.nav.farod.sink.runs = &far_runs;
      const std::size_t far_before = far_runs.size();
      auto attach_farod = [&] {
        if (far_runs.size() > far_before && !runs.empty()) {
          runs.back().has_farod = true;
          runs.back().farod = far_runs.back();
        }
      };
      if (opt.hal == "mixed") {
        std::string can_log;
        if (!opt.out.empty()) {
          std::filesystem::create_directories(opt.out);
          can_log = opt.out + "/can_" + std::to_string(p.seed) + ".log";
          std::filesystem::remove(can_log);
        }
        firmware::MixedDevices wired(*robot, config, can_log);
        wired.start();
        runs.push_back(firmware::run_fast(*robot, run_config, opt, wired.overrides()));
        attach_farod();
        wired.stop();
        wired.report_into(runs.back().events);
        continue;
      }
      if (opt.dump > 0) install_dump(*robot, opt);
      // --dump and --script use the scripted drive: they are about the sensors, not the brain.
      const bool scripted = opt.mode == "route" || opt.dump > 0 || !script.empty();
      runs.push_back(scripted ? firmware::run_scripted(*robot, config, opt, script)
                              : firmware::run_fast(*robot, run_config, opt));
      attach_farod();
    }
    firmware::print_report(opt, world_file, runs);
    for (const firmware::RunResult& r : runs)
      if (r.reboot_requested) {
        firmware::write_outputs(opt, world, runs);
        return firmware::kRebootExitCode;
      }
    firmware::write_outputs(opt, world, runs);
    if (opt.dump > 0 &&
        !cv::imwrite(opt.out + "/overview.png", sim::render_overview(world, runs[0].truth.path)))
      throw std::runtime_error(opt.out + "/overview.png: cannot write");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "nearfard: %s\n", e.what());
    return 1;
  }
  return 0;
}
