avd_add_library(eval
  SOURCES metrics.cc predictions.cc report.cc run_shard.cc runner.cc score.cc
  PUBLIC_DEPS avd_pipeline avd_dataset avd_core opencv_core
  PRIVATE_DEPS Threads::Threads)
