avd_add_library(synth
  SOURCES audio.cc camera.cc catalogue.cc impact_bank.cc physics.cc render.cc sensors.cc session.cc
          synth_options.cc
  PUBLIC_DEPS avd_core avd_media avd_lidar avd_stereo Eigen3::Eigen opencv_core
  PRIVATE_DEPS opencv_imgproc Threads::Threads)
