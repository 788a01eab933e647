#include "libavd/pipeline/depth.h"

#include <cmath>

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

}  // namespace avd::pipeline
