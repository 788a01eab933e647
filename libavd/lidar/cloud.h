// Point clouds from any of the formats a rig records: Livox LVX (v1.0, v1.1, LVX2), PCD and PLY
// (through PCL), as a PCL cloud whose intensity is the return's reflectivity (0-255).
#pragma once

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <filesystem>

namespace avd::lidar {

using Cloud = pcl::PointCloud<pcl::PointXYZI>;

// By extension: .lvx/.lvx2, .pcd, .ply. "No return" (0, 0, 0) points and NaN points are dropped.
// Fields named intensity or reflectivity become the intensity; clouds without one get 0.
Cloud::Ptr ReadPointCloud(const std::filesystem::path& path);

}  // namespace avd::lidar
