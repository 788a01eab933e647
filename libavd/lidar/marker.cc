#include "libavd/lidar/marker.h"

#include <pcl/search/kdtree.h>
#include <pcl/segmentation/extract_clusters.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "libavd/core/error.h"

namespace avd::lidar {
namespace {
constexpr const char* kComponent = "lidar.marker";
}

void MarkerOptions::Check() const {
  CheckOption(search_radius_m > 0, kComponent, "search_radius_m must be > 0");
  CheckOption(min_reflectivity >= 0 && min_reflectivity <= 255, kComponent,
              "min_reflectivity must lie in [0, 255]");
  CheckOption(cluster_tolerance_m > 0 && cluster_tolerance_per_m >= 0, kComponent,
              "cluster_tolerance_m must be > 0 and cluster_tolerance_per_m >= 0");
  CheckOption(min_points >= 1, kComponent, "min_points must be >= 1");
}

MarkerFit FindMarker(const Cloud& cloud, const Eigen::Vector3d& hint, const MarkerOptions& o) {
  o.Check();
  auto bright = std::make_shared<Cloud>();
  for (const auto& p : cloud) {
    if (p.intensity < o.min_reflectivity) continue;
    if ((Eigen::Vector3d(p.x, p.y, p.z) - hint).norm() > o.search_radius_m) continue;
    bright->push_back(p);
  }
  auto where = [&] { return StrCat("near [", hint.x(), ", ", hint.y(), ", ", hint.z(), "] m"); };
  if (static_cast<int>(bright->size()) < o.min_points) {
    throw Error(kComponent, StrCat("no marker ", where(), ": ", bright->size(),
                                   " returns of reflectivity >= ", o.min_reflectivity, " within ",
                                   o.search_radius_m, " m (", o.min_points, " needed)"));
  }
  auto tree = std::make_shared<pcl::search::KdTree<pcl::PointXYZI>>();
  tree->setInputCloud(bright);
  std::vector<pcl::PointIndices> clusters;
  pcl::EuclideanClusterExtraction<pcl::PointXYZI> ec;
  ec.setClusterTolerance(std::max(o.cluster_tolerance_m, o.cluster_tolerance_per_m * hint.norm()));
  ec.setMinClusterSize(o.min_points);
  ec.setMaxClusterSize(std::numeric_limits<int>::max());
  ec.setSearchMethod(tree);
  ec.setInputCloud(bright);
  ec.extract(clusters);
  if (clusters.empty()) {
    throw Error(kComponent, StrCat("no marker ", where(), ": the ", bright->size(),
                                   " bright returns form no cluster of ", o.min_points, " points"));
  }
  MarkerFit best;
  best.hint_distance_m = std::numeric_limits<double>::infinity();
  for (const pcl::PointIndices& c : clusters) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (int i : c.indices)
      sum += bright->points[static_cast<size_t>(i)].getVector3fMap().cast<double>();
    const Eigen::Vector3d centroid = sum / static_cast<double>(c.indices.size());
    const double d = (centroid - hint).norm();
    if (d >= best.hint_distance_m) continue;
    Eigen::Vector3d var = Eigen::Vector3d::Zero();
    for (int i : c.indices) {
      const Eigen::Vector3d q =
          bright->points[static_cast<size_t>(i)].getVector3fMap().cast<double>() - centroid;
      var += q.cwiseProduct(q);
    }
    best.centroid = centroid;
    best.spread_m = (var / static_cast<double>(c.indices.size())).cwiseSqrt();
    best.points = static_cast<int>(c.indices.size());
    best.hint_distance_m = d;
    const double per_point = std::sqrt(best.spread_m.squaredNorm() + 0.02 * 0.02);
    best.centroid_sigma_m = per_point / std::sqrt(static_cast<double>(best.points));
  }
  return best;
}

}  // namespace avd::lidar
