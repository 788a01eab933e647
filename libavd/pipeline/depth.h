// Depth from flash-to-bang timing (paper §III): d = c·v·T/(c − v) with T = t_audio − t_video −
// t_hw, v from the air temperature. Sign convention: a device whose audio clock runs t_hw_s late
// against its video clock has t_hw_s > 0 (the paper's T_hardware is −t_hw_s).
#pragma once

#include <opencv2/core/types.hpp>
#include <optional>
#include <utility>

#include "libavd/core/air.h"

namespace avd::pipeline {

using avd::kSpeedOfLight_m_s;  // libavd/core/air.h
using avd::SpeedOfSound;

// Range (m) from the two clock readings of one collision; negative when the sound precedes the
// light by more than t_hw (a mismatched pair).
double RangeFromTimes(double t_video_s, double t_audio_s, double t_hw_s, double temperature_c);

// The offset that makes a pair give `range_m`: t_audio − t_video − range·(1/v − 1/c).
double OffsetFor(double t_video_s, double t_audio_s, double range_m, double temperature_c);

// The latest video time of a contact whose sound is heard at t_audio_s from at least
// min_range_m away: the sound cannot arrive before the light and its own flight.
double LatestContact(double t_audio_s, double t_hw_s, double min_range_m, double temperature_c);

// The ranges at which an object of a physical size in [size_min_m, size_max_m] looks as large as
// `box` (its longer side, in pixels of a camera with this focal length and principal point;
// without one the box's centre is taken as on axis). Pinhole: depth = focal
// · size / extent, range = depth · |ray through the box centre|. An object a few metres away cannot
// have made a sound that travelled 80 m.
std::pair<double, double> RangeFromApparentSize(const cv::Rect& box, double focal_px,
                                                std::optional<cv::Point2d> principal_px,
                                                double size_min_m, double size_max_m);

}  // namespace avd::pipeline
