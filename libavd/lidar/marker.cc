#include "libavd/lidar/marker.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <unordered_map>
#include <vector>

#include "libavd/core/error.h"

namespace avd::lidar {
namespace {
constexpr const char* kComponent = "lidar.marker";

// Union-find over the grid's cells, by index.
struct Components {
  std::vector<int> parent;
  int Find(int i) {
    while (parent[static_cast<size_t>(i)] != i) {
      parent[static_cast<size_t>(i)] = parent[static_cast<size_t>(parent[static_cast<size_t>(i)])];
      i = parent[static_cast<size_t>(i)];
    }
    return i;
  }
  void Join(int a, int b) { parent[static_cast<size_t>(Find(a))] = Find(b); }
};

// The clusters of `pts` whose points are chained by gaps under `tol` (the connected components
// PCL's EuclideanClusterExtraction finds, with its float distances), each's indices ascending and
// the clusters by size, largest first, as PCL gives them. On a grid of cells tol/sqrt(3) wide, the
// points of a cell are all within tol of one another: a cell joins as a whole, and two cells in
// reach are compared only until one pair of their points is close enough. A near scan puts 15K
// bright returns on a board, thousands within tol of each point: PCL's radius searches took
// 2.8 s for such a board, this takes milliseconds.
std::vector<std::vector<int>> Clusters(const Cloud& pts, double tol) {
  const double side = tol / std::sqrt(3.0);
  const auto tol2 = static_cast<float>(tol * tol);
  auto key = [&](const pcl::PointXYZI& p) {
    return std::array<int64_t, 3>{static_cast<int64_t>(std::floor(p.x / side)),
                                  static_cast<int64_t>(std::floor(p.y / side)),
                                  static_cast<int64_t>(std::floor(p.z / side))};
  };
  auto hash = [](const std::array<int64_t, 3>& k) {
    return static_cast<size_t>((k[0] * 73856093) ^ (k[1] * 19349663) ^ (k[2] * 83492791));
  };
  std::unordered_map<std::array<int64_t, 3>, int, decltype(hash)> cell_of(64, hash);
  std::vector<std::vector<int>> members;
  std::vector<std::array<int64_t, 3>> keys;
  for (size_t i = 0; i < pts.size(); ++i) {
    const auto k = key(pts[i]);
    const auto [it, fresh] = cell_of.emplace(k, static_cast<int>(members.size()));
    if (fresh) {
      members.emplace_back();
      keys.push_back(k);
    }
    members[static_cast<size_t>(it->second)].push_back(static_cast<int>(i));
  }
  auto close = [&](int a, int b) {
    for (int i : members[static_cast<size_t>(a)]) {
      for (int j : members[static_cast<size_t>(b)]) {
        const auto& p = pts[static_cast<size_t>(i)];
        const auto& q = pts[static_cast<size_t>(j)];
        const float dx = p.x - q.x, dy = p.y - q.y, dz = p.z - q.z;
        if (dx * dx + dy * dy + dz * dz < tol2) return true;
      }
    }
    return false;
  };
  Components uf{std::vector<int>(members.size())};
  std::iota(uf.parent.begin(), uf.parent.end(), 0);
  for (size_t c = 0; c < members.size(); ++c) {
    for (int64_t dx = -2; dx <= 2; ++dx) {
      for (int64_t dy = -2; dy <= 2; ++dy) {
        for (int64_t dz = -2; dz <= 2; ++dz) {
          // Cells two apart on every axis lie tol apart at least: out of reach.
          if (std::abs(dx) == 2 && std::abs(dy) == 2 && std::abs(dz) == 2) continue;
          const auto it = cell_of.find({keys[c][0] + dx, keys[c][1] + dy, keys[c][2] + dz});
          if (it == cell_of.end() || it->second <= static_cast<int>(c)) continue;
          if (uf.Find(static_cast<int>(c)) != uf.Find(it->second) &&
              close(static_cast<int>(c), it->second))
            uf.Join(static_cast<int>(c), it->second);
        }
      }
    }
  }
  std::unordered_map<int, std::vector<int>> by_root;
  for (size_t c = 0; c < members.size(); ++c) {
    auto& v = by_root[uf.Find(static_cast<int>(c))];
    v.insert(v.end(), members[c].begin(), members[c].end());
  }
  std::vector<std::vector<int>> out;
  for (auto& [root, v] : by_root) {
    std::sort(v.begin(), v.end());
    out.push_back(std::move(v));
  }
  std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) {
    return a.size() != b.size() ? a.size() > b.size() : a.front() < b.front();
  });
  return out;
}
}  // namespace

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
  std::vector<std::vector<int>> clusters =
      Clusters(*bright, std::max(o.cluster_tolerance_m, o.cluster_tolerance_per_m * hint.norm()));
  std::erase_if(clusters, [&](const std::vector<int>& c) {
    return static_cast<int>(c.size()) < o.min_points;
  });
  if (clusters.empty()) {
    throw Error(kComponent, StrCat("no marker ", where(), ": the ", bright->size(),
                                   " bright returns form no cluster of ", o.min_points, " points"));
  }
  MarkerFit best;
  best.hint_distance_m = std::numeric_limits<double>::infinity();
  for (const std::vector<int>& c : clusters) {
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    for (int i : c) sum += bright->points[static_cast<size_t>(i)].getVector3fMap().cast<double>();
    const Eigen::Vector3d centroid = sum / static_cast<double>(c.size());
    const double d = (centroid - hint).norm();
    if (d >= best.hint_distance_m) continue;
    Eigen::Vector3d var = Eigen::Vector3d::Zero();
    for (int i : c) {
      const Eigen::Vector3d q =
          bright->points[static_cast<size_t>(i)].getVector3fMap().cast<double>() - centroid;
      var += q.cwiseProduct(q);
    }
    best.centroid = centroid;
    best.spread_m = (var / static_cast<double>(c.size())).cwiseSqrt();
    best.points = static_cast<int>(c.size());
    best.hint_distance_m = d;
    const double per_point = std::sqrt(best.spread_m.squaredNorm() + 0.02 * 0.02);
    best.centroid_sigma_m = per_point / std::sqrt(static_cast<double>(best.points));
  }
  return best;
}

}  // namespace avd::lidar
