// nearfar-tool stereo: the firmware's stereo stage on any pair, for debugging on your own
// images. Writes disparity.png, cloud.ply, ground.json and fastod_cost.png into --out.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "nav/fastod/fastod.hpp"
#include "nav/ground/ground_estimator.hpp"
#include "nav/map/vehicle_map.hpp"
#include "nav/stereo/camera_info.hpp"
#include "nav/stereo/disparity.hpp"
#include "nav/stereo/point_cloud_builder.hpp"
#include "nav/stereo/rectifier.hpp"
#include "tools/nearfar_tool/commands.hpp"

namespace nearfar::tool {
namespace {

cv::Mat read_image(const std::string& path) {
  cv::Mat m = cv::imread(path, cv::IMREAD_COLOR);
  if (m.empty()) throw std::runtime_error(path + ": cannot read image");
  return m;
}

// A cost map picture of the vehicle map's near range: polar, drawn top-down, robot at the
// bottom centre; green free, red lethal, grey unknown.
cv::Mat draw_cost(const VehicleMap& vm, double range_m) {
  const int px = 400;
  cv::Mat img(px, px, CV_8UC3, cv::Scalar(90, 90, 90));
  const double scale = px / (2.0 * range_m);
  for (int y = 0; y < px; ++y) {
    for (int x = 0; x < px; ++x) {
      const double fx = (px - 1 - y) / scale, fy = (px / 2.0 - x) / scale;
      int a, r;
      if (!vm.cell_of(fx, fy, a, r) || vm.range_of(r) > range_m || vm.confidence(a, r) <= 0.f)
        continue;
      const float c = vm.cost(a, r);
      img.at<cv::Vec3b>(y, x) =
          cv::Vec3b(40, static_cast<uchar>(200 * (1 - c)), static_cast<uchar>(255 * c));
    }
  }
  return img;
}

}  // namespace

int stereo_command(const Args& args) {
  const std::string left = args.get("--left"), right = args.get("--right");
  const std::string calib = args.get("--calib"), out = args.get("--out");
  const std::string calib_right = args.get_or("--calib-right", "");
  StereoRig rig = read_stereo_calibration(calib, calib_right);
  // Mounting on the robot (the stereo files know only the cameras).
  rig.mount.camera_height_m = args.number_or("--camera-height", rig.mount.camera_height_m);
  rig.mount.camera_pitch_deg = args.number_or("--camera-pitch", rig.mount.camera_pitch_deg);
  Rectifier rect(rig, static_cast<int>(args.number_or("--width", 0)));
  cv::Mat l = read_image(left), r = read_image(right), lr, rr;
  if (l.size() != rect.input_size() || r.size() != rect.input_size())
    throw std::runtime_error(left + ": image size " + std::to_string(l.cols) + "x" +
                             std::to_string(l.rows) + " does not match the calibration's " +
                             std::to_string(rect.input_size().width) + "x" +
                             std::to_string(rect.input_size().height));
  rect.rectify(l, r, lr, rr);
  DisparityParams dp;
  const std::string algo = args.get_or("--algorithm", "rt_bm");
  if (algo == "bm")
    dp.algo = DisparityParams::Algo::bm;
  else if (algo == "sgbm")
    dp.algo = DisparityParams::Algo::sgbm;
  else if (algo != "rt_bm")
    throw UsageError("--algorithm: must be rt_bm, bm or sgbm");
  dp.num_disparities = static_cast<int>(args.number_or("--num-disparities", dp.num_disparities));
  dp.validate();
  DisparityEngine engine(dp, lr.size());
  cv::Mat disp;
  engine.compute(lr, rr, disp);
  const StereoCalibration& c = rect.calibration();
  CloudBuilder builder(c);
  PointCloud cloud(builder.max_points(lr.size()));
  builder.build(disp, cloud);
  GroundEstimator ground_est({}, c);
  const GroundPlane g = ground_est.estimate(cloud);
  VehicleMap vm;
  FastOd fastod({}, vm.params());
  fastod.detect(cloud, g, vm);

  std::filesystem::create_directories(out);
  cv::Mat vis;
  disp.convertTo(vis, CV_8U, 255.0 / dp.num_disparities);
  cv::applyColorMap(vis, vis, cv::COLORMAP_JET);
  vis.setTo(cv::Scalar(0, 0, 0), disp <= 0);
  if (!cv::imwrite(out + "/disparity.png", vis))
    throw std::runtime_error(out + "/disparity.png: cannot write");
  std::ofstream ply(out + "/cloud.ply");
  ply << "ply\nformat ascii 1.0\ncomment robot frame (REP-103), metres\nelement vertex "
      << cloud.size()
      << "\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty "
         "uchar "
         "green\nproperty uchar blue\nend_header\n";
  for (const CloudPoint& p : cloud) {
    const cv::Vec3b bgr = lr.at<cv::Vec3b>(static_cast<int>(p.v), static_cast<int>(p.u));
    ply << p.x << ' ' << p.y << ' ' << p.z << ' ' << int(bgr[2]) << ' ' << int(bgr[1]) << ' '
        << int(bgr[0]) << '\n';
  }
  if (!ply) throw std::runtime_error(out + "/cloud.ply: cannot write");
  std::ofstream js(out + "/ground.json");
  js << "{\"valid\": " << (g.valid ? "true" : "false") << ", \"failure\": \"" << g.failure
     << "\", \"normal\": [" << g.normal.x() << ", " << g.normal.y() << ", " << g.normal.z()
     << "], \"offset_m\": " << g.offset_m << ", \"camera_height_m\": " << g.camera_height_m
     << ", \"pitch_deg\": " << g.pitch_deg << ", \"roll_deg\": " << g.roll_deg
     << ", \"inlier_ratio\": " << g.inlier_ratio << ", \"points\": " << cloud.size() << "}\n";
  if (!js) throw std::runtime_error(out + "/ground.json: cannot write");
  if (!cv::imwrite(out + "/fastod_cost.png", draw_cost(vm, FastOdParams{}.range_m)))
    throw std::runtime_error(out + "/fastod_cost.png: cannot write");
  std::printf(
      "stereo: %zu points, ground %s (height %.3f m, pitch %.2f deg, inliers %.0f%%) -> %s\n",
      cloud.size(), g.valid ? "found" : g.failure, g.camera_height_m, g.pitch_deg,
      100 * g.inlier_ratio, out.c_str());
  return 0;
}

}  // namespace nearfar::tool
