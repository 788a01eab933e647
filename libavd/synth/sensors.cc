#include "libavd/synth/sensors.h"

#include <cmath>
#include <limits>
#include <numbers>
#include <opencv2/imgproc.hpp>

#include "libavd/core/stats.h"
#include "libavd/synth/render.h"
#include "libavd/synth/rng.h"

namespace avd::synth {
namespace {}

std::vector<lidar::LidarPoint> ScanLidar(const std::vector<Anchor>& anchors, const Rig& rig,
                                         const LidarScanOptions& o, uint64_t seed) {
  Rng rng(seed);
  const auto n = static_cast<size_t>(o.duration_s * o.points_per_s);
  std::vector<lidar::LidarPoint> pts;
  pts.reserve(n);
  const double half_fov = 0.5 * o.fov_deg * kPi / 180.0;
  const Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  for (size_t k = 0; k < n; ++k) {
    const double t = static_cast<double>(k) / o.points_per_s;
    // A rosette: the off-axis angle swings in and out while the azimuth turns, at
    // incommensurate rates, so the pattern never repeats and coverage grows with time.
    const double rho = half_fov * std::abs(std::sin(2 * kPi * 127.31 * t));
    const double phi = 2 * kPi * 71.93 * t;
    const Eigen::Vector3d d(std::cos(rho), std::sin(rho) * std::cos(phi),
                            std::sin(rho) * std::sin(phi));
    int what = 0;
    double s = CastStatic(anchors, rig.ground_z(), origin, d, &what, /*far_range_m=*/85.0);
    lidar::LidarPoint p;
    p.timestamp_ns = static_cast<uint64_t>(std::llround(t * 1e9));
    // Dark ground at grazing incidence returns less and less with range.
    const bool lost = what == 0 || s > o.max_range_m ||
                      (what == 1 && s > 30.0 && rng.Uniform() < std::min(0.8, (s - 30.0) / 60.0));
    if (lost) {
      rng.Normal();  // keep the stream aligned whether or not the point returns
      pts.push_back(p);
      continue;
    }
    s += rng.Normal(0.0, o.range_noise_m);
    const Eigen::Vector3d hit = origin + s * d;
    p.x = static_cast<float>(hit.x());
    p.y = static_cast<float>(hit.y());
    p.z = static_cast<float>(hit.z());
    if (what == 2) {
      p.reflectivity = static_cast<uint8_t>(std::clamp(240.0 + rng.Normal(0, 6), 200.0, 255.0));
    } else if (what == 1) {
      p.reflectivity = static_cast<uint8_t>(std::clamp(
          12.0 + 30.0 * Fbm(hit.x(), hit.y(), 2.0, 2, seed) + rng.Normal(0, 3), 1.0, 90.0));
    } else {
      p.reflectivity = static_cast<uint8_t>(std::clamp(55.0 + rng.Normal(0, 8), 1.0, 120.0));
    }
    pts.push_back(p);
  }
  return pts;
}

double ZedDepthSigma(double depth_m, const Rig& rig, const ZedOptions& o) {
  return depth_m * depth_m * o.disparity_noise_px / (rig.zed.fx * rig.zed_baseline_m);
}

cv::Mat RenderZedDepth(const std::vector<Anchor>& anchors, const Rig& rig, const ZedOptions& o,
                       uint64_t seed) {
  const Camera& cam = rig.zed;
  Rng rng(seed);
  // Stereo errors are smooth over patches (matching windows): correlated noise from a coarse
  // grid, plus a little per pixel.
  cv::Mat coarse(cam.height / 16 + 2, cam.width / 16 + 2, CV_32F);
  for (int y = 0; y < coarse.rows; ++y) {
    for (int x = 0; x < coarse.cols; ++x) coarse.at<float>(y, x) = static_cast<float>(rng.Normal());
  }
  cv::Mat smooth;
  cv::resize(coarse, smooth, cv::Size(cam.width, cam.height), 0, 0, cv::INTER_CUBIC);
  cv::Mat depth(cam.height, cam.width, CV_32F);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (int y = 0; y < cam.height; ++y) {
    for (int x = 0; x < cam.width; ++x) {
      const Eigen::Vector3d d = cam.Ray(x, y).normalized();
      int what = 0;
      const double s = CastStatic(anchors, rig.ground_z(), cam.center_w, d, &what);
      double z = nan;
      if (what == 1 || what == 2) {
        z = cam.ToCamera(cam.center_w + s * d).z();
        const double sigma = ZedDepthSigma(z, rig, o);
        z += sigma * (0.8 * smooth.at<float>(y, x) + 0.6 * rng.Normal());
        if (rng.Uniform() < o.invalid_share || z <= 0.3 || z > o.max_depth_m) z = nan;
      } else {
        rng.Normal();
        rng.Uniform();
      }
      depth.at<float>(y, x) = static_cast<float>(z);
    }
  }
  return depth;
}

}  // namespace avd::synth
