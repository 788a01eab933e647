// The synth's ground-truth sensors (synth/sensors.cc): the lidar scan round-trips through LVX.
#include "libavd/synth/sensors.h"

#include <gtest/gtest.h>

#include "libavd/lidar/lvx.h"
#include "libavd/synth/session.h"
#include "support/test_support.h"
#include "synth/synth_support.h"

namespace avd::synth {
namespace {

using test_helpers::Small;

TEST(Lidar, ScanRoundTripsThroughLvx) {
  SynthOptions o = Small("unused", 4, 3);
  const SessionPlan plan = PlanSession(o);
  LidarScanOptions lo;
  lo.duration_s = 0.05;
  const auto pts = ScanLidar(plan.anchors, plan.rig, lo, 99);
  test::TempDir dir;
  lidar::LvxDevice dev;
  dev.type = 6;
  lidar::WriteLvx(dir / "scan.lvx", {dev}, pts);
  lidar::LvxReadOptions ro;
  ro.keep_zero_points = true;
  const lidar::LvxFile f = lidar::ReadLvx(dir / "scan.lvx", ro);
  ASSERT_GE(f.points.size(), pts.size());  // the last package is padded with zero points
  for (size_t i = 0; i < pts.size(); ++i) {
    // Stored in whole millimetres.
    EXPECT_NEAR(f.points[i].x, pts[i].x, 0.00051);
    EXPECT_NEAR(f.points[i].y, pts[i].y, 0.00051);
    EXPECT_NEAR(f.points[i].z, pts[i].z, 0.00051);
    EXPECT_EQ(f.points[i].reflectivity, pts[i].reflectivity);
  }
  EXPECT_EQ(f.devices.at(0).type, 6);
  EXPECT_EQ(f.data_types, std::vector<int>{2});
  // The markers stand out: every anchor has bright returns near its board.
  for (const Anchor& a : plan.anchors) {
    int bright = 0;
    for (const auto& p : pts) {
      if (p.reflectivity >= 150 &&
          (Eigen::Vector3d(p.x, p.y, p.z) - a.marker.center_m).norm() < 1.0)
        ++bright;
    }
    EXPECT_GT(bright, 0) << a.id;
  }
}

}  // namespace
}  // namespace avd::synth
