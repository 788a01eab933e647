// The ground-truth sensors of the rig: a Livox Mid-70 scan (non-repetitive rosette, ~2 cm range
// noise) and ZED 2 depth maps (stereo error growing with the square of depth).
#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "libavd/lidar/lvx.h"
#include "libavd/synth/scene.h"

namespace avd::synth {

struct LidarScanOptions {
  // Static markers are surveyed, not tracked: 6 s of the rosette puts 15+ returns on a 0.5 m board
  // anywhere at 65 m (2 s: as few as 3, and the build rejects an anchor under min_points).
  double duration_s = 6.0;
  double points_per_s = 100000;  // Mid-70
  double fov_deg = 70.4;         // circular
  double range_noise_m = 0.02;
  double max_range_m = 90.0;
};

// Points as the Mid-70 reports them in its own frame, zero points where nothing returned.
std::vector<lidar::LidarPoint> ScanLidar(const std::vector<Anchor>& anchors, const Rig& rig,
                                         const LidarScanOptions& options, uint64_t seed);

struct ZedOptions {
  double disparity_noise_px = 0.13;  // σ of the disparity: σ_z = z²·σ_d / (f·B)
  double invalid_share = 0.015;      // pixels stereo matching leaves empty
  double max_depth_m = 65.0;
};

// σ of the ZED depth at depth z.
double ZedDepthSigma(double depth_m, const Rig& rig, const ZedOptions& options);

// A ZED depth map (CV_32F metres, NaN = no depth) of the static scene.
cv::Mat RenderZedDepth(const std::vector<Anchor>& anchors, const Rig& rig,
                       const ZedOptions& options, uint64_t seed);

}  // namespace avd::synth
