// Depth maps as ZED (and Kinect) tools export them: 16-bit PNG/TIFF in millimetres (0 = no
// depth), or 32-bit float PFM in metres (NaN/inf = no depth). In memory: CV_32F metres with NaN
// where there is no depth.
#pragma once

#include <filesystem>
#include <opencv2/core.hpp>

namespace avd::stereo {

// Reads PNG/TIFF (16-bit mm) or PFM (float, metres unless `pfm_unit_m` says otherwise).
cv::Mat ReadDepthMap(const std::filesystem::path& path, double pfm_unit_m = 1.0);

// Writes 16-bit PNG in mm: NaN/inf/<= 0 become 0, depths past 65.535 m are clipped to it.
void WriteDepthPng16(const std::filesystem::path& path, const cv::Mat& depth_m);
// Writes float PFM in metres (NaN where no depth).
void WriteDepthPfm(const std::filesystem::path& path, const cv::Mat& depth_m);

struct DepthSample {
  double depth_m = 0.0;   // NaN when no valid pixel
  int valid = 0;          // valid pixels in the window
  double spread_m = 0.0;  // median absolute deviation of the valid pixels
};
// Median of the valid depths in a (2r+1)^2 window at (u, v), as a robust anchor depth.
DepthSample SampleDepth(const cv::Mat& depth_m, double u, double v, int radius_px = 2);

}  // namespace avd::stereo
