avd_add_library(media
  SOURCES audio_reader.cc clip_writer.cc ffmpeg_util.cc probe.cc sound_file.cc video_reader.cc
  PUBLIC_DEPS avd_core opencv_core
  PRIVATE_DEPS PkgConfig::FFMPEG PkgConfig::SNDFILE opencv_imgproc)
