#pragma once
// The distance-normalized image pyramid of FAR-OD (Hadsell et al., sec. 5.1 and Fig. 3).
//
// 1. Horizon leveling: the left image is rotated about its centre by horizon_roll_rad() of the
//    ground plane, so that every footline becomes one image row ("warp the image to level the
//    horizon"). The rotated image sits in a canvas padded above and below (border pixels
//    replicated: the nearest real pixel is a better guess than black, whose edges a feature
//    extractor would take for an obstacle's), so that near bands whose crop runs past the image
//    bottom can still be cut.
// 2. Bands: for band k at depth Z_k = nearest_m * band_ratio^k, a sub-image is cropped centred on
//    the (leveled) footline, as the paper says ("centered around an imaginary footline"): the
//    feet of objects, which the paper calls critical, sit in its middle row with the ground in
//    front of them below and their lower part above. Its height spans band_height_m of world
//    height at Z_k, fy * band_height_m / Z_k rows, and it is resampled to band_rows rows, its
//    width by the same factor s_k = band_rows Z_k / (fy band_height_m). An object's size in a
//    band therefore does not depend on its distance; a band pixel is band_height_m / band_rows
//    metres at every band. Downsampled bands are area-averaged (each band pixel the mean of
//    its footprint, partial pixels weighted: no aliasing), upsampled (far) ones bilinear; both
//    place the crop to a fraction of a pixel, and to_band / to_original give the mapping.
//    Both resamplers are ours rather than cv::resize / cv::warpAffine, which allocate scratch
//    memory inside every call (and need whole-pixel crops for area averaging).
// 3. Windows: window_w x window_h windows every window_stride band columns along each valid
//    band, vertically centred in it, each with the ground point under its centre on the
//    footline ("foot point"): original-image pixel and, through foot_camera / foot_robot, XYZ.
//
// A band is valid when its footline has disparity > 0 and crosses the original image, and its
// leveled row is inside the image rows; other bands (below the image bottom, beyond the
// horizon, or every band when the plane is not valid) are zeroed and get no windows.
#include <cstddef>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "nav/core/calibration.hpp"
#include "nav/core/ground_plane.hpp"
#include "nav/farod/footline.hpp"

namespace nearfar {

struct PyramidParams {
  int bands = kPaperBands;
  double band_ratio = 1.189207115002721;  // 2^(1/4), the paper's
  // 1.0 m to 1.0 * 2^(23/4) = 53.8 m: the last bands reach past the vehicle map's 40 m (the
  // paper's maps cover 5-35 m); below ~1.4 m the ground is under the image bottom of a camera
  // 1 m high pitched 12 deg (those bands come back when the robot pitches nose-down).
  double nearest_m = 1.0;
  // World height a band spans: 1 m, the robot's height (FastOdParams::robot_height_m). A window
  // then shows the lower 0.5 m of whatever stands on its footline, and below it the ground just
  // in front: enough to tell a bush's foot from a path's edge.
  double band_height_m = 1.0;
  // 11 rows, the height of the paper's 20x11 windows: the window is then the whole band height
  // and an odd height puts the footline on the centre of a row. The paper gives 12 px (text)
  // and 20 px (Fig. 3 caption) for the bands; 11 is the size its windows fix.
  int band_rows = 11;
  int window_w = 20, window_h = 11;
  // 5 band px = 0.45 m across at every distance with the defaults: windows overlap by 3/4.
  int window_stride = 5;
  int max_band_width = 0;  // 0: no cap; else wider bands keep their central columns
};

// Throws std::invalid_argument naming the first bad parameter.
void validate(const PyramidParams& p);

struct PyramidBand {
  bool valid = false;
  double distance_m = 0.0;  // depth of the footline
  double disparity = 0.0;
  double scale = 0.0;  // band px per original px, s_k
  cv::Mat image;       // band_rows x width, CV_8UC3; zero when not valid
  // Leveled px per band px (1 / scale), and the crop's left edge in the leveled image (fixed at
  // construction: every band spans the image's columns, or its central ones when capped).
  double pitch = 0.0;
  double crop_left = 0.0;
  // This frame's geometry (meaningful when valid): the footline's row in the leveled image and
  // the crop's top edge, half a band's height above it. Pixel-centre coordinates.
  double row_in_leveled = 0.0;
  double crop_top = 0.0;
};

struct PyramidWindow {
  int band = 0;
  int x = 0, y = 0;  // top-left in the band image
  // Foot point: the footline under the window's centre column, in the original image.
  double u = 0.0, v = 0.0;
  // Original-image columns where the window's left and right edges meet the footline.
  double u_begin = 0.0, u_end = 0.0;
};

class DistancePyramid {
 public:
  // Allocates every band image (its width depends only on the calibration and the band's
  // distance), the leveled canvas and the window list's capacity. Throws
  // std::invalid_argument on bad parameters or a calibration without size, fx, fy, baseline.
  DistancePyramid(const PyramidParams& params, const StereoCalibration& cal);

  // left: the rectified left image, CV_8UC3 of the calibration's size (else
  // std::invalid_argument). No heap allocation: every output goes into the buffers made at
  // construction (band images, canvas and window list keep their data pointers).
  void build(const cv::Mat& left, const GroundPlane& g);

  const std::vector<PyramidBand>& bands() const { return bands_; }
  const std::vector<PyramidWindow>& windows() const { return windows_; }
  // A view into the band image, no copy.
  cv::Mat window(const PyramidWindow& w) const;
  // Band pixel (x, y) <-> original-image pixel, pixel-centre coordinates, with this frame's
  // leveling and crop. No heap allocation.
  cv::Point2d to_original(int band, double x, double y) const;
  cv::Point2d to_band(int band, double u, double v) const;
  // The foot point's XYZ (footline.hpp: ground_point_camera / _robot); empty if the window's
  // band is not valid this frame.
  std::optional<Eigen::Vector3d> foot_camera(const PyramidWindow& w) const;
  std::optional<Eigen::Vector3d> foot_robot(const PyramidWindow& w) const;
  // The rotation applied by the last build (horizon_roll_rad of its plane, 0 if invalid).
  double roll_rad() const { return roll_; }
  const cv::Mat& leveled() const { return canvas_; }  // rows [pad, pad + height) = the image
  int pad_rows() const { return pad_; }

  // Every band stacked, farthest on top, centred, one black row between: a picture like the
  // paper's Fig. 3. Allocates (for logs and figures, not the real-time path).
  cv::Mat render() const;

  const PyramidParams& params() const { return p_; }

 private:
  cv::Point2d leveled_to_original(double ul, double vl) const;
  cv::Point2d original_to_leveled(double u, double v) const;
  void level(const cv::Mat& left);
  void bilinear_resample(PyramidBand& b);
  void area_resample(PyramidBand& b);

  PyramidParams p_;
  StereoCalibration cal_;
  GroundPlane plane_;
  std::vector<PyramidBand> bands_;
  std::vector<PyramidWindow> windows_;
  cv::Mat canvas_;          // leveled image with pad_ rows above and below
  std::vector<float> acc_;  // one canvas row of weighted sums, for area_resample
  int pad_ = 0;
  double roll_ = 0.0, cos_ = 1.0, sin_ = 0.0;
  double uc_ = 0.0, vc_ = 0.0;  // rotation centre: the image centre
};

}  // namespace nearfar
