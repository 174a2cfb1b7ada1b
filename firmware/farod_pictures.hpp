#pragma once
// FAR-OD's pictures, drawn off the real-time path (the pictures thread and the report):
//   farod_figure       like Hadsell et al.'s Fig. 7: the input image, the stereo labels drawn
//                      on it, and the long-range map (robot at the bottom, 35 m up).
//   farod_error_plot   like their Fig. 8: the held-out error rate over FAR-OD frames, one curve
//                      per run.
// Both allocate (they make images); neither is called on the loop's thread.
#include <span>
#include <vector>

#include <opencv2/core.hpp>

#include "firmware/farod_worker.hpp"

namespace nearfar::firmware {

// Three panels of the snapshot's image size side by side, with a caption row.
cv::Mat farod_figure(const FarodSnapshot& s);

// Error rate (0..1, NaN = no held-out window that frame) per frame, one vector per run; frames
// beyond max_frames are not drawn (0 = all).
cv::Mat farod_error_plot(std::span<const std::vector<double>> runs, int max_frames = 0);

}  // namespace nearfar::firmware
