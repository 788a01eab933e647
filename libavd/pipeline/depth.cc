#include "libavd/pipeline/depth.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace avd::pipeline {

double RangeFromTimes(double t_video_s, double t_audio_s, double t_hw_s, double temperature_c) {
  const double v = SpeedOfSound(temperature_c);
  const double c = kSpeedOfLight_m_s;
  const double t = t_audio_s - t_video_s - t_hw_s;
  return c * v * t / (c - v);
}

double OffsetFor(double t_video_s, double t_audio_s, double range_m, double temperature_c) {
  const double v = SpeedOfSound(temperature_c);
  return t_audio_s - t_video_s - range_m * (1.0 / v - 1.0 / kSpeedOfLight_m_s);
}

// t_audio - t_video - t_hw = range (1/v - 1/c), solved for t_video: OffsetFor's formula with the
// two times' places swapped.
double LatestContact(double t_audio_s, double t_hw_s, double min_range_m, double temperature_c) {
  return OffsetFor(t_hw_s, t_audio_s, min_range_m, temperature_c);
}

std::pair<double, double> RangeFromApparentSize(const cv::Rect& box, double focal_px,
                                                std::optional<cv::Point2d> principal_px,
                                                double size_min_m, double size_max_m) {
  const double extent_px = std::max(box.width, box.height);
  if (!(focal_px > 0) || extent_px <= 0) return {0.0, std::numeric_limits<double>::infinity()};
  double ray = 1.0;
  if (principal_px) {
    const double x = (box.x + 0.5 * box.width - principal_px->x) / focal_px;
    const double y = (box.y + 0.5 * box.height - principal_px->y) / focal_px;
    ray = std::sqrt(1 + x * x + y * y);
  }
  const double per_m = focal_px / extent_px * ray;  // range per metre of object size
  return {size_min_m * per_m, size_max_m * per_m};
}

}  // namespace avd::pipeline
