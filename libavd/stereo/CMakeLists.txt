avd_add_library(stereo SOURCES depth_map.cc PUBLIC_DEPS avd_core opencv_core PRIVATE_DEPS opencv_imgcodecs)
