avd_add_library(eval
  SOURCES clip_calibration.cc metrics.cc predictions.cc report.cc report_html.cc report_page.cc report_rows.cc
    run_shard.cc runner.cc score.cc strip.cc svg_plot.cc
  PUBLIC_DEPS avd_pipeline avd_dataset avd_core opencv_core
  PRIVATE_DEPS opencv_imgproc Threads::Threads)
