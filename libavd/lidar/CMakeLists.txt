avd_add_library(lidar SOURCES lvx.cc PUBLIC_DEPS avd_core)
