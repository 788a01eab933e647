// Finding an anchor's reflective marker in a scan (design §4): the cluster of bright returns
// nearest a person's rough hint, its centroid and spread.
#pragma once

#include <Eigen/Core>

#include "libavd/lidar/cloud.h"

namespace avd::lidar {

struct MarkerOptions {
  double search_radius_m = 2.0;      // around the hint
  double min_reflectivity = 150;     // retro-reflective tape returns 200+, grass 10-50
  double cluster_tolerance_m = 0.2;  // neighbours closer than this join a cluster ...
  // ... or than this much per metre of the hint's range: a scanner's returns spread with
  // distance (0.01 rad: a far board's few returns lie half a metre apart at 50 m).
  double cluster_tolerance_per_m = 0.01;
  int min_points = 3;
  void Check() const;
};

struct MarkerFit {
  Eigen::Vector3d centroid;
  Eigen::Vector3d spread_m;  // standard deviation per axis
  int points = 0;
  double hint_distance_m = 0;  // centroid to hint
  // Uncertainty of the centroid: the spread over sqrt(points), a floor for the sensor's range
  // noise (2 cm) over sqrt(points) included.
  double centroid_sigma_m = 0;
};

// Throws an Error naming the hint when no cluster with enough bright points lies within the
// search radius.
MarkerFit FindMarker(const Cloud& cloud, const Eigen::Vector3d& hint_m,
                     const MarkerOptions& options = {});

}  // namespace avd::lidar
