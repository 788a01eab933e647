// The two speeds of flash-to-bang (paper §III): light, and sound in dry air at a temperature.
// One definition for the generator, the dataset card and the pipeline, so that truth and
// estimate can never use different air.
#pragma once

#include <cmath>

namespace avd {

constexpr double kSpeedOfLight_m_s = 299792458.0;

// 331.3·sqrt(1 + T/273.15) m/s (343.2 m/s at 20 °C).
inline double SpeedOfSound(double temperature_c) {
  return 331.3 * std::sqrt(1.0 + temperature_c / 273.15);
}

}  // namespace avd
