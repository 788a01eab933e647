// The synth's ground-truth sensors (synth/sensors.cc): the lidar scan round-trips through LVX.
#include "libavd/synth/sensors.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "libavd/lidar/lvx.h"
#include "libavd/lidar/marker.h"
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

TEST(Lidar, FarBoardsGetEnoughReturnsForTheirMarkerInTheDefaultScan) {
  // The paper's far anchors (up to 65 m) with 0.5 m boards anywhere in the synth's +-30 degrees:
  // the rosette of a default scan (6 s) puts enough returns on each that the build's marker
  // search finds it near its centre. (A 2 s scan left as few as 3 returns on a board at 65 m,
  // one short of a rejected anchor.)
  const Rig rig = PlanSession(Small("unused", 2, 3)).rig;
  const LidarScanOptions lo;
  int worst = 1 << 30;
  for (const double range_m : {52.0, 65.0}) {
    for (double az_deg = -30; az_deg <= 30; az_deg += 7.5) {
      const double az = az_deg * std::numbers::pi / 180.0;
      const Eigen::Vector3d away(std::cos(az), std::sin(az), 0);
      Anchor a;
      a.contact_point_m = Eigen::Vector3d(0, 0, rig.ground_z()) + range_m * away;
      a.marker.normal = -away;
      a.marker.center_m =
          a.contact_point_m + 0.35 * away + Eigen::Vector3d(0, 0, 0.5 * a.marker.height_m);
      a.hint_m = a.marker.center_m;
      const auto pts = ScanLidar({a}, rig, lo, 5);
      lidar::Cloud cloud;
      int on_board = 0;
      for (const auto& p : pts) {
        if (p.x == 0 && p.y == 0 && p.z == 0) continue;
        pcl::PointXYZI q;
        q.x = p.x;
        q.y = p.y;
        q.z = p.z;
        q.intensity = p.reflectivity;
        cloud.push_back(q);
        on_board += p.reflectivity >= 150 ? 1 : 0;
      }
      worst = std::min(worst, on_board);
      const lidar::MarkerFit fit = lidar::FindMarker(cloud, a.marker.center_m);
      EXPECT_GE(fit.points, 10) << range_m << " m at " << az_deg << " deg";
      EXPECT_LT((fit.centroid - a.marker.center_m).norm(), 0.1) << range_m << " m at " << az_deg;
    }
  }
  RecordProperty("fewest_board_returns", worst);
}

}  // namespace
}  // namespace avd::synth
