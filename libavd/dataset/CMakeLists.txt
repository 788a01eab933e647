avd_add_library(dataset
  SOURCES assembler.cc build.cc build_config.cc build_entry.cc build_plan.cc build_recording.cc delta.cc event_record.cc h5.cc manifest.cc
          reader.cc sequence_writer.cc split.cc
  PUBLIC_DEPS avd_core avd_media avd_lidar avd_stereo PkgConfig::HDF5 Eigen3::Eigen opencv_core
  PRIVATE_DEPS PkgConfig::DEFLATE opencv_imgproc Threads::Threads)
