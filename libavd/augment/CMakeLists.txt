avd_add_library(augment
  SOURCES augment.cc augment_options.cc pairs.cc paste.cc plan.cc
  PUBLIC_DEPS avd_dataset avd_core opencv_core
  PRIVATE_DEPS opencv_imgproc Threads::Threads)
