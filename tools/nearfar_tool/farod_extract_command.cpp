// nearfar-tool farod-extract LOGDIR OUTDIR: one training shard of tools/farod_train (README.md
// there: windows.npy, labels.npy, meta.json) from a recorded log, labelled by the firmware's own
// stages. The log is played back through hal/replay on its own timeline, and every frame goes
// through the navigator's stereo front half (firmware/navigator.cpp: rectify to fastod_width,
// disparity, cloud, ground plane, with the robot configuration's parameters), so that the ground
// tracker sees the frame sequence the robot saw. Every --every-th frame then goes through FAR-OD's
// labelling stages as nav/farod/farod.cpp's FarOd::step() composes them, in its order: the
// quad-tree moved to a robot past a quarter of its side, the pyramid of the left image rectified
// to FAR-OD's width, the stereo labels, decay, accumulation at the robot's pose, and the lookup
// that gives every window its training label. FarOd has no labelling-only entry point (its
// constructor needs a feature net and step() trains), so those stages are composed here with
// the same classes and FarOdParams' defaults (each a default-constructed stage struct; the
// robot configuration does not set them).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "firmware/json_text.hpp"
#include "firmware/robot_config.hpp"
#include "hal/replay/replay_robot.hpp"
#include "nav/farod/label_quadtree.hpp"
#include "nav/farod/pyramid.hpp"
#include "nav/farod/stereo_labels.hpp"
#include "nav/ground/ground_estimator.hpp"
#include "nav/stereo/disparity.hpp"
#include "nav/stereo/point_cloud_builder.hpp"
#include "nav/stereo/rectifier.hpp"
#include "tools/nearfar_tool/commands.hpp"

namespace nearfar::tool {
namespace {

namespace fs = std::filesystem;

// The loop's poll period (firmware/config: loop.poll_ms): the replay clock advances in these
// steps, so every frame is taken with the newest pose the loop would have had with it.
constexpr std::int64_t kPollNs = 5'000'000;

// Written under a temporary name and renamed: the trainer never sees a half-written shard file.
void write_file(const fs::path& path, const std::string& head, const std::uint8_t* data,
                std::size_t bytes) {
  const fs::path tmp = path.string() + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) throw std::runtime_error(tmp.string() + ": cannot create");
    f.write(head.data(), static_cast<std::streamsize>(head.size()));
    if (bytes) f.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(bytes));
    if (!f) throw std::runtime_error(tmp.string() + ": write failed (disk full?)");
  }
  fs::rename(tmp, path);
}

// NumPy format 1.0, the recipe of tools/farod_train/README.md.
std::string npy_header(const std::string& shape) {
  std::string dict = "{'descr': '|u1', 'fortran_order': False, 'shape': " + shape + ", }";
  const std::size_t total = (10 + dict.size() + 1 + 63) / 64 * 64;
  dict.append(total - 10 - dict.size() - 1, ' ');
  dict += '\n';
  const auto len = static_cast<std::uint16_t>(dict.size());
  std::string h = "\x93NUMPY";
  h += '\x01';
  h += '\x00';
  h += static_cast<char>(len & 0xff);
  h += static_cast<char>(len >> 8);
  return h + dict;
}

// "nearfard --mode fast, world NAME, seed S" (firmware/fast_drive.cpp) -> NAME, S; other
// descriptions (a log recorded on the robot) give "unknown" and -1.
void parse_description(const std::string& d, std::string& world, long long& seed) {
  world = "unknown";
  seed = -1;
  const auto w = d.find("world ");
  if (w != std::string::npos) {
    const auto end = d.find(',', w);
    world = d.substr(w + 6, end == std::string::npos ? std::string::npos : end - w - 6);
  }
  const auto s = d.find("seed ");
  if (s != std::string::npos) {
    try {
      seed = std::stoll(d.substr(s + 5));
    } catch (const std::exception&) {
      seed = -1;
    }
  }
}

struct Totals {
  std::int64_t frames_in_log = 0, frames = 0, ground_valid = 0, no_pose = 0;
  std::int64_t stereo_labelled = 0;
  std::array<std::int64_t, kFarOdClasses> per_class{};
};

}  // namespace

int farod_extract_command(const std::string& log_dir, const std::string& out_dir,
                          const Args& args) {
  const double every_d = args.number_or("--every", 2);
  if (!(every_d >= 1) || every_d != std::floor(every_d) || every_d > 1000)
    throw UsageError("--every: must be an integer in 1..1000, got " + args.get_or("--every", ""));
  const auto every = static_cast<std::int64_t>(every_d);
  // nav.farod.width of the firmware configuration: FAR-OD sees the left image at 320x240.
  const double width_d = args.number_or("--width", 320);
  if (!(width_d >= 16) || width_d != std::floor(width_d))
    throw UsageError("--width: must be an integer >= 16, got " + args.get_or("--width", ""));
  const std::string config_path = args.get_or("--config", "");
  const firmware::RobotConfig config = firmware::load_robot_config(config_path);
  const firmware::NavParams& np = config.nav;

  std::unique_ptr<replay::ReplayRobot> robot = replay::open_replay(log_dir);
  const replay::ReplayInfo info = robot->info();
  if (info.truncated) std::fprintf(stderr, "farod-extract: warning: %s\n", info.detail.c_str());
  const StereoCalibration cal = robot->camera().calibration();
  const int farod_width = static_cast<int>(width_d);
  if (cal.width < std::max(np.fastod_width, farod_width))
    throw std::runtime_error(log_dir + "/records.bin: header: the frames are " +
                             std::to_string(cal.width) + " px wide, narrower than FAR-OD's " +
                             std::to_string(farod_width) + " or nav.fastod_width " +
                             std::to_string(np.fastod_width));

  // The navigator's front half (firmware/navigator.cpp, NearMode::vision), and the left image
  // at FAR-OD's width.
  Rectifier full(cal, farod_width), small(cal, np.fastod_width);
  const StereoCalibration& fc = full.calibration();
  const StereoCalibration& sc = small.calibration();
  DisparityEngine disparity(np.disparity, {sc.width, sc.height});
  CloudBuilder cloud_builder(sc, 1, 1.2 * std::max(np.ground.max_range_m, np.fastod.range_m));
  GroundEstimator ground_est(np.ground, sc);
  const double cloud_scale = static_cast<double>(fc.width) / sc.width;
  cv::Mat left(fc.height, fc.width, CV_8UC3), right(fc.height, fc.width, CV_8UC3);
  cv::Mat left_s(sc.height, sc.width, CV_8UC3), right_s(sc.height, sc.width, CV_8UC3);
  cv::Mat disp(sc.height, sc.width, CV_32F);
  PointCloud cloud;
  cloud.reserve(cloud_builder.max_points({sc.width, sc.height}));

  // FAR-OD's labelling stages with FarOdParams' defaults, as FarOd builds them.
  const PyramidParams pp;
  DistancePyramid pyr(pp, fc);
  StereoLabeler labeler(StereoLabelParams{}, pp, fc);
  LabelQuadTree tree(LabelQuadTreeParams{});
  std::vector<WindowLabel> labels(labeler.max_windows());
  std::vector<LabelCell> cells(labeler.max_windows());
  const int wh = pp.window_h, ww = pp.window_w;
  std::vector<std::uint8_t> windows, classes;

  hal::StereoCamera& camera = robot->camera();
  hal::PoseSource& pose_source = robot->pose();
  if (!camera.activate() || !pose_source.activate())
    throw std::runtime_error(log_dir + ": the replayed camera or pose source did not activate");
  hal::StereoFrame frame;
  hal::PoseEstimate pose;
  bool have_pose = false;
  Totals t;
  hal::Clock& clock = robot->clock();
  while (!robot->finished()) {
    clock.sleep_until(clock.now_ns() + kPollNs);
    if (pose_source.read_latest(pose)) have_pose = true;
    if (!camera.read_latest(frame)) continue;
    if (pose_source.read_latest(pose)) have_pose = true;
    const std::int64_t k = t.frames_in_log++;
    full.rectify(frame.left, frame.right, left, right);
    small.rectify(frame.left, frame.right, left_s, right_s);
    disparity.compute(left_s, right_s, disp);
    cloud_builder.build(disp, cloud);
    const GroundPlane g = ground_est.estimate(cloud);
    if (k % every != 0) continue;
    if (!have_pose) {
      ++t.no_pose;
      continue;
    }
    ++t.frames;
    if (!g.valid) continue;
    ++t.ground_valid;
    const Pose2& rp = pose.pose;
    const LabelQuadTreeParams& qp = tree.params();
    if (std::hypot(rp.x - qp.centre_x, rp.y - qp.centre_y) > 0.25 * qp.side_m)
      tree.clear(rp.x, rp.y);
    const std::int64_t stamp = frame.left_stamp_ns;
    pyr.build(left, g);
    t.stereo_labelled += labeler.label(pyr, cloud, cloud_scale, g, labels);
    tree.decay(stamp);
    labeler.accumulate(pyr, labels, rp, stamp, tree);
    labeler.lookup(pyr, labels, rp, stamp, tree, cells);
    const auto& ws = pyr.windows();
    for (std::size_t i = 0; i < ws.size(); ++i) {
      FarOdLabel l;
      if (!to_label(cells[i].decision, l) || !pyr.foot_robot(ws[i])) continue;
      const cv::Mat view = pyr.window(ws[i]);
      for (int r = 0; r < wh; ++r) {
        const std::uint8_t* row = view.ptr<std::uint8_t>(r);
        windows.insert(windows.end(), row, row + static_cast<std::size_t>(ww) * 3);
      }
      classes.push_back(static_cast<std::uint8_t>(l));
      ++t.per_class[static_cast<std::size_t>(index_of(l))];
    }
  }
  if (t.frames_in_log == 0)
    throw std::runtime_error(log_dir + "/records.bin: no frame records: nothing to label");
  if (classes.empty())
    throw std::runtime_error(
        log_dir + ": no window got a stereo label (" + std::to_string(t.frames) +
        " frames taken, " + std::to_string(t.ground_valid) + " with a ground plane" +
        (t.no_pose ? ", " + std::to_string(t.no_pose) + " without a pose" : "") + ")");

  fs::create_directories(out_dir);
  const std::string n = std::to_string(classes.size());
  write_file(fs::path(out_dir) / "windows.npy",
             npy_header("(" + n + ", " + std::to_string(wh) + ", " + std::to_string(ww) + ", 3)"),
             windows.data(), windows.size());
  write_file(fs::path(out_dir) / "labels.npy", npy_header("(" + n + ",)"), classes.data(),
             classes.size());
  std::string world;
  long long seed;
  parse_description(robot->header().description, world, seed);
  std::ostringstream m;
  m << "{\n  \"world\": " << firmware::json_quoted(world) << ",\n  \"seed\": " << seed
    << ",\n  \"frames\": " << t.frames << ",\n  \"source\": " << firmware::json_quoted(log_dir)
    << ",\n  \"description\": " << firmware::json_quoted(robot->header().description)
    << ",\n  \"frames_in_log\": " << t.frames_in_log << ",\n  \"every\": " << every
    << ",\n  \"frames_with_ground\": " << t.ground_valid
    << ",\n  \"frames_without_pose\": " << t.no_pose
    << ",\n  \"stereo_labelled_windows\": " << t.stereo_labelled << ",\n  \"windows\": " << n
    << ",\n  \"windows_per_class\": {\"ground\": " << t.per_class[0]
    << ", \"obstacle\": " << t.per_class[1] << ", \"blocked\": " << t.per_class[2]
    << "},\n  \"image\": [" << cal.width << ", " << cal.height << "], \"farod_image\": ["
    << fc.width << ", " << fc.height << "], \"cloud_width\": " << sc.width << ",\n  \"config\": "
    << firmware::json_quoted(config_path.empty() ? "(defaults)" : config_path)
    << ",\n  \"log\": " << firmware::json_quoted(info.detail)
    << ",\n  \"log_truncated\": " << (info.truncated ? "true" : "false")
    << ",\n  \"labels\": \"nav/farod: StereoLabeler label + accumulate + lookup, FarOdParams "
       "defaults\"\n}\n";
  const std::string meta = m.str();
  write_file(fs::path(out_dir) / "meta.json", meta,
             reinterpret_cast<const std::uint8_t*>(meta.data()), 0);
  std::printf("%s: %lld of %lld frames, %s windows (ground %lld, obstacle %lld, blocked %lld)\n",
              out_dir.c_str(), static_cast<long long>(t.frames),
              static_cast<long long>(t.frames_in_log), n.c_str(),
              static_cast<long long>(t.per_class[0]), static_cast<long long>(t.per_class[1]),
              static_cast<long long>(t.per_class[2]));
  return 0;
}

}  // namespace nearfar::tool
