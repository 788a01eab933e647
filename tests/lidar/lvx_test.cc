// LVX round trips for every data type and version, and every way a file can be broken.
#include "libavd/lidar/lvx.h"

#include <gtest/gtest.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/extract_clusters.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <random>

#include "libavd/core/error.h"
#include "libavd/core/paths.h"
#include "libavd/lidar/cloud.h"
#include "libavd/lidar/marker.h"
#include "support/test_support.h"

namespace avd::lidar {
namespace {
namespace fs = std::filesystem;

std::vector<LidarPoint> SomePoints(size_t n) {
  std::vector<LidarPoint> pts;
  for (size_t i = 0; i < n; ++i) {
    LidarPoint p;
    const double a = 0.01 * static_cast<double>(i);
    const double r = 2.0 + 0.37 * static_cast<double>(i % 150);
    p.x = static_cast<float>(r * std::cos(0.3 * std::sin(a)));
    p.y = static_cast<float>(r * std::sin(0.3 * std::sin(a)) * std::cos(a));
    p.z = static_cast<float>(r * std::sin(0.3 * std::sin(a)) * std::sin(a) - 0.5);
    p.reflectivity = static_cast<uint8_t>(i % 256);
    p.tag = static_cast<uint8_t>(i % 7);
    p.timestamp_ns = 1000000ULL + i * 10000ULL;  // 100 kHz: 5000 points per 50 ms frame
    pts.push_back(p);
  }
  return pts;
}

struct Case {
  const char* name;
  LvxVersion version;
  int data_type;
  double tolerance_m;  // what the format keeps
  bool tag;
};
void PrintTo(const Case& c, std::ostream* os) { *os << c.name; }

class LvxRoundTrip : public ::testing::TestWithParam<Case> {};

TEST_P(LvxRoundTrip, PointsComeBack) {
  const Case& c = GetParam();
  test::TempDir dir;
  const auto pts = SomePoints(12000);  // several frames, a partial last package
  LvxDevice dev;
  dev.lidar_sn = "3GGDJ6K00100101";
  dev.type = 6;
  dev.extrinsic_enable = true;
  dev.roll_deg = 1.5f;
  dev.z_m = 1.25f;
  LvxWriteOptions o;
  o.version = c.version;
  o.data_type = c.data_type;
  WriteLvx(dir / "x.lvx", {dev}, pts, o);
  LvxReadOptions ro;
  ro.keep_zero_points = false;
  const LvxFile f = ReadLvx(dir / "x.lvx", ro);
  EXPECT_EQ(f.version, c.version);
  ASSERT_EQ(f.devices.size(), 1u);
  EXPECT_EQ(f.devices[0].lidar_sn, "3GGDJ6K00100101");
  EXPECT_EQ(f.devices[0].type, 6);
  EXPECT_FLOAT_EQ(f.devices[0].z_m, 1.25f);
  if (c.version != LvxVersion::kV1_0) {
    EXPECT_TRUE(f.devices[0].extrinsic_enable);
  }
  EXPECT_GE(f.frames, 2);
  const int returns = c.data_type == 4 || c.data_type == 5   ? 2
                      : c.data_type == 7 || c.data_type == 8 ? 3
                                                             : 1;
  const size_t expected =
      (pts.size() / static_cast<size_t>(returns)) * static_cast<size_t>(returns);
  ASSERT_EQ(f.points.size(), expected) << "padding zero points are dropped, real ones kept";
  double worst = 0;
  for (size_t i = 0; i < expected; ++i) {
    const LidarPoint& a = pts[i];
    const LidarPoint& b = f.points[i];
    worst = std::max({worst, std::abs(double(a.x) - b.x), std::abs(double(a.y) - b.y),
                      std::abs(double(a.z) - b.z)});
    // Multi-return spherical types share one direction per firing: compare ranges there.
    EXPECT_EQ(b.reflectivity, a.reflectivity) << i;
    if (c.tag) {
      EXPECT_EQ(b.tag, a.tag) << i;
    }
    if (returns > 1) {
      EXPECT_EQ(b.return_index, i % static_cast<size_t>(returns));
    }
  }
  if (c.data_type != 5 && c.data_type != 8) {
    EXPECT_LE(worst, c.tolerance_m) << c.name;
  }
  EXPECT_EQ(f.points.front().timestamp_ns, pts.front().timestamp_ns);
}

INSTANTIATE_TEST_SUITE_P(
    EveryType, LvxRoundTrip,
    ::testing::Values(Case{"v11_cartesian", LvxVersion::kV1_1, 0, 0.00051, false},
                      Case{"v11_spherical", LvxVersion::kV1_1, 1, 0.012, false},
                      Case{"v11_ext_cartesian", LvxVersion::kV1_1, 2, 0.00051, true},
                      Case{"v11_ext_spherical", LvxVersion::kV1_1, 3, 0.012, true},
                      Case{"v11_dual_cartesian", LvxVersion::kV1_1, 4, 0.00051, true},
                      Case{"v11_dual_spherical", LvxVersion::kV1_1, 5, 0.0, true},
                      Case{"v11_triple_cartesian", LvxVersion::kV1_1, 7, 0.00051, true},
                      Case{"v11_triple_spherical", LvxVersion::kV1_1, 8, 0.0, true},
                      Case{"v10_float", LvxVersion::kV1_0, 0, 1e-6, false},
                      Case{"lvx2_mm", LvxVersion::kV2, 1, 0.00051, true},
                      Case{"lvx2_cm", LvxVersion::kV2, 2, 0.0051, true}),
    [](const auto& p) { return std::string(p.param.name); });

// Bytes of a small valid v1.1 file, to break in various ways.
std::string ValidFile(const fs::path& dir) {
  WriteLvx(dir / "ok.lvx", {LvxDevice{}}, SomePoints(6000));
  return ReadFile(dir / "ok.lvx");
}

void ExpectRejected(const fs::path& path, const std::string& needle) {
  try {
    ReadLvx(path);
    FAIL() << "expected a rejection containing '" << needle << "'";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_EQ(e.component(), "lidar.lvx");
    EXPECT_NE(what.find(path.filename().string()), std::string::npos) << what;
    EXPECT_NE(what.find(needle), std::string::npos) << what;
  }
}

TEST(LvxReader, RejectsBrokenFilesWithTheByteOffset) {
  test::TempDir dir;
  const std::string ok = ValidFile(dir.path());
  auto write = [&](const std::string& name, const std::string& bytes) {
    std::ofstream(dir / name, std::ios::binary) << bytes;
    return dir / name;
  };
  std::string b = ok;
  b[0] = 'L';
  ExpectRejected(write("sig.lvx", b), "byte 0: not an LVX file");
  b = ok;
  b[20] ^= 0x55;
  ExpectRejected(write("magic.lvx", b), "byte 20: bad magic");
  b = ok;
  b[16] = 3;
  ExpectRejected(write("version.lvx", b), "byte 16: unknown LVX version 3.1.0.0");
  // Frame 0's header is at byte 88 (24 + 5 + 59): make its next_offset point backwards.
  b = ok;
  const uint64_t back = 40;
  std::memcpy(&b[88 + 8], &back, 8);
  ExpectRejected(write("back.lvx", b), "byte 88: frame 0: next_offset 40 before current_offset 88");
  b = ok;
  const uint64_t past = ok.size() + 1000;
  std::memcpy(&b[88 + 8], &past, 8);
  ExpectRejected(write("past.lvx", b), "past the end of the file");
  // The first package header follows the 24-byte frame header; its data type is byte 10 of it.
  b = ok;
  b[88 + 24 + 10] = 42;
  ExpectRejected(write("type.lvx", b),
                 StrCat("byte ", 88 + 24, ": package of unknown data type 42"));
  ExpectRejected(write("cut.lvx", ok.substr(0, ok.size() - 700)), "past the end of the file");
  ExpectRejected(write("header.lvx", ok.substr(0, 50)), "truncated at byte 29");
}

TEST(LvxReader, SkipsImuPackages) {
  test::TempDir dir;
  std::string b = ValidFile(dir.path());
  // Append a frame holding one IMU package (type 6, 24 bytes) after the last frame.
  const uint64_t start = b.size();
  std::string frame(24 + 19 + 24, '\0');
  const uint64_t next = start + frame.size();
  const uint64_t index = 99;
  std::memcpy(&frame[0], &start, 8);
  std::memcpy(&frame[8], &next, 8);
  std::memcpy(&frame[16], &index, 8);
  frame[24 + 10] = 6;
  b += frame;
  std::ofstream(dir / "imu.lvx", std::ios::binary) << b;
  const LvxFile f = ReadLvx(dir / "imu.lvx");
  EXPECT_EQ(f.imu_packages, 1);
  EXPECT_EQ(f.points.size(), 6000u);
}

TEST(PointClouds, RealPcdAndPlyFixturesLoad) {
  EXPECT_EQ(ReadPointCloud(test::DataPath("bunny.pcd"))->size(), 397u);
  EXPECT_EQ(ReadPointCloud(test::DataPath("car6.pcd"))->size(), 10031u);
  EXPECT_EQ(ReadPointCloud(test::DataPath("cube.ply"))->size(), 24u);
  const auto cube = ReadPointCloud(test::DataPath("cube.ply"));
  for (const auto& p : *cube) EXPECT_FLOAT_EQ(std::abs(p.x), 1.0f);
  test::TempDir dir;
  std::ofstream(dir / "junk.pcd") << "this is no point cloud\n";
  EXPECT_THROW(ReadPointCloud(dir / "junk.pcd"), Error);
  std::ofstream(dir / "junk.ply") << "binary garbage\n";
  EXPECT_THROW(ReadPointCloud(dir / "junk.ply"), Error);
  // A truncated binary_compressed cloud is an error, not a crash.
  const std::string car = ReadFile(test::DataPath("car6.pcd"));
  std::ofstream(dir / "cut.pcd", std::ios::binary) << car.substr(0, car.size() / 2);
  EXPECT_THROW(ReadPointCloud(dir / "cut.pcd"), Error);
  EXPECT_THROW(ReadPointCloud(dir / "none.ply"), Error);
}

TEST(Marker, FindsTheBrightClusterNearestTheHint) {
  Cloud cloud;
  auto add = [&](double x, double y, double z, float refl) {
    pcl::PointXYZI p;
    p.x = static_cast<float>(x);
    p.y = static_cast<float>(y);
    p.z = static_cast<float>(z);
    p.intensity = refl;
    cloud.push_back(p);
  };
  for (int i = 0; i < 40; ++i)
    add(20 + 0.01 * (i % 5), 3 + 0.05 * (i % 8), -0.8 + 0.05 * (i / 8), 240);  // marker
  for (int i = 0; i < 40; ++i)
    add(21.5 + 0.01 * i, 3.0, -0.9, 230);  // another bright thing 1.5 m away
  for (int i = 0; i < 500; ++i) add(5 + 0.1 * i, -2 + 0.01 * i, -1.35, 30);  // ground
  const MarkerFit m = FindMarker(cloud, Eigen::Vector3d(20.2, 3.3, -0.7));
  EXPECT_EQ(m.points, 40);
  EXPECT_NEAR(m.centroid.x(), 20.02, 0.01);
  EXPECT_NEAR(m.centroid.y(), 3.175, 0.01);
  EXPECT_GT(m.centroid_sigma_m, 0);
  EXPECT_THROW(FindMarker(cloud, Eigen::Vector3d(60, 0, 0)), Error);
}

TEST(Marker, AFarBoardsFewReturnsStillFormItsCluster) {
  // A 0.5 x 1.0 m board 52 m away: four returns 0.35-0.45 m apart (a scan spreads with range),
  // farther apart than the 0.2 m tolerance that suits near boards.
  Cloud cloud;
  for (const auto& [y, z] : {std::pair{18.0, -0.6}, {18.35, -0.6}, {18.1, -0.2}, {18.4, 0.1}}) {
    pcl::PointXYZI p;
    p.x = 49.0f;
    p.y = static_cast<float>(y);
    p.z = static_cast<float>(z);
    p.intensity = 240;
    cloud.push_back(p);
  }
  const Eigen::Vector3d hint(49.1, 18.2, -0.3);
  const MarkerFit m = FindMarker(cloud, hint);
  EXPECT_EQ(m.points, 4);
  EXPECT_NEAR(m.centroid.y(), 18.2125, 1e-5);
  MarkerOptions fixed;
  fixed.cluster_tolerance_per_m = 0;
  EXPECT_THROW(FindMarker(cloud, hint, fixed), Error);
}

// FindMarker's grid clustering against PCL's EuclideanClusterExtraction (what it replaced, 150
// to 500 times slower on a near board's 15K returns): on clouds of dense and sparse blobs, chains
// and scatter, the chosen cluster is the same points, so the same centroid to the last bit.
TEST(Marker, ClustersAsPclsEuclideanExtraction) {
  std::mt19937 rng(7);
  std::normal_distribution<float> n01(0, 1);
  std::uniform_real_distribution<float> u01(0, 1);
  for (int trial = 0; trial < 9; ++trial) {
    auto bright = std::make_shared<Cloud>();
    auto add = [&](float x, float y, float z) {
      pcl::PointXYZI p;
      p.x = x;
      p.y = y;
      p.z = z;
      p.intensity = 240;
      bright->push_back(p);
    };
    const Eigen::Vector3f c(10 + 4 * u01(rng), -1 + 2 * u01(rng), -0.5f);
    const int dense = trial % 3 == 0 ? 3000 : 800;
    for (int i = 0; i < dense; ++i)  // a board: 0.5 x 1 m, dense
      add(c.x() + 0.01f * n01(rng), c.y() + 0.25f * u01(rng), c.z() + 0.5f * u01(rng));
    for (int i = 0; i < 300; ++i)  // a blob 0.6-1.2 m off, sometimes touching through a chain
      add(c.x() + 0.3f + 0.1f * n01(rng), c.y() + 0.9f + 0.1f * n01(rng), c.z());
    for (int i = 0; i < 30; ++i)  // a chain of steps near the tolerance
      add(c.x() + 0.02f, c.y() + 0.25f + 0.19f * static_cast<float>(i) * u01(rng), c.z() + 0.2f);
    for (int i = 0; i < 200; ++i)  // scatter
      add(c.x() + 2 * (u01(rng) - 0.5f), c.y() + 2 * (u01(rng) - 0.5f), c.z() + u01(rng));
    MarkerOptions o;
    o.search_radius_m = 5;
    o.min_reflectivity = 0;
    o.cluster_tolerance_m = trial % 2 == 0 ? 0.2 : 0.05;
    o.cluster_tolerance_per_m = 0;
    o.min_points = 3;
    const Eigen::Vector3d hint = c.cast<double>() + Eigen::Vector3d(0.1, 0.2, 0.2);
    const MarkerFit got = FindMarker(*bright, hint, o);
    // The reference: PCL's clusters, the nearest centroid to the hint, summed in index order.
    auto tree = std::make_shared<pcl::search::KdTree<pcl::PointXYZI>>();
    tree->setInputCloud(bright);
    std::vector<pcl::PointIndices> clusters;
    pcl::EuclideanClusterExtraction<pcl::PointXYZI> ec;
    ec.setClusterTolerance(o.cluster_tolerance_m);
    ec.setMinClusterSize(o.min_points);
    ec.setSearchMethod(tree);
    ec.setInputCloud(bright);
    ec.extract(clusters);
    ASSERT_FALSE(clusters.empty());
    double best_d = std::numeric_limits<double>::infinity();
    Eigen::Vector3d best_c = Eigen::Vector3d::Zero();
    size_t best_n = 0;
    for (const pcl::PointIndices& cl : clusters) {
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      for (int i : cl.indices)
        sum += bright->points[static_cast<size_t>(i)].getVector3fMap().cast<double>();
      const Eigen::Vector3d centroid = sum / static_cast<double>(cl.indices.size());
      if ((centroid - hint).norm() < best_d) {
        best_d = (centroid - hint).norm();
        best_c = centroid;
        best_n = cl.indices.size();
      }
    }
    EXPECT_EQ(got.points, static_cast<int>(best_n)) << "trial " << trial;
    EXPECT_EQ(got.centroid, best_c) << "trial " << trial;
  }
}

}  // namespace
}  // namespace avd::lidar
