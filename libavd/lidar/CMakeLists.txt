find_package(PCL 1.13 REQUIRED COMPONENTS common io kdtree search segmentation)
avd_add_library(lidar SOURCES cloud.cc lvx.cc marker.cc
  PUBLIC_DEPS avd_core pcl_common Eigen3::Eigen
  PRIVATE_DEPS pcl_io pcl_kdtree pcl_search pcl_segmentation)
