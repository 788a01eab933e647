#include "libavd/core/air.h"

#include <gtest/gtest.h>

namespace avd {
namespace {

TEST(Air, SpeedOfSoundAtTheUsualTemperatures) {
  EXPECT_NEAR(SpeedOfSound(0.0), 331.3, 1e-9);
  EXPECT_NEAR(SpeedOfSound(20.0), 343.21, 0.01);
  EXPECT_NEAR(SpeedOfSound(-10.0), 325.2, 0.05);
  // About 0.58 m/s per kelvin near room temperature: a 5 °C mistake is a 0.85 % range error.
  EXPECT_NEAR(SpeedOfSound(25.0) - SpeedOfSound(20.0), 2.915, 0.005);
}

}  // namespace
}  // namespace avd
