#pragma once
// A top view of a world (ground materials with hill shading, obstacles, regions) with the
// robot's path: the picture to look at first when a run goes wrong.
#include <vector>

#include <opencv2/core.hpp>

#include "hal/sim/world.hpp"

namespace nearfar::sim {

// BGR image at `px_per_m` (reduced so that the longer side is at most max_px). North (+y) up.
cv::Mat render_overview(const World& world, const std::vector<Vec2>& path, double px_per_m = 10.0,
                        int max_px = 1400);

}  // namespace nearfar::sim
