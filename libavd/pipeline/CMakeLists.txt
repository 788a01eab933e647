avd_add_library(pipeline
  SOURCES audio_onset.cc contact.cc depth.cc foreground.cc frame_level.cc models.cc pipeline.cc segment.cc
          sequence.cc stream.cc visual_events.cc
  PUBLIC_DEPS avd_core avd_media opencv_core
  PRIVATE_DEPS opencv_imgproc opencv_video opencv_dnn)
