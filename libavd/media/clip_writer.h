// Writing clips: H.264 video with given per-frame PTS (240 fps and VFR) and PCM or AAC audio in
// MOV/MP4, so that reading them back gives the same times (design §3). The file appears under
// its name only when Finish() succeeds; an interrupted write leaves the previous file intact.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

#include "libavd/media/types.h"

namespace avd::media {

enum class AudioCodec { kNone, kAac, kPcm16, kPcm24, kPcmFloat };

struct ClipWriterOptions {
  // Video; width == 0 writes no video track.
  int width = 0;
  int height = 0;
  // Time base of the frame PTS. 1/600 is what an iPhone writes (240 fps frames then alternate
  // 2 and 3 ticks); use a finer one (e.g. 1/240000) for exactly regular 240 fps timestamps.
  TimeBase video_time_base{1, 600};
  double nominal_fps = 240.0;  // rate-control and container hint only; PTS are what count
  int crf = 23;                // libx264 quality (23 ~ a phone's bitrate at 720p)
  std::string preset = "veryfast";
  int max_b_frames = 0;  // -1: libx264's default (3); phones write none
  int gop_size = 0;      // 0: libx264's default
  int threads = 0;       // encoder threads; 0: libx264 chooses

  // Audio; kNone writes no audio track.
  AudioCodec audio_codec = AudioCodec::kNone;
  int sample_rate_hz = 48000;
  int channels = 1;
  int audio_bitrate = 192000;  // AAC only
  // Time of the first audio sample on the container clock (an empty edit delays the track).
  // Must be 0 for AAC: FFmpeg's MOV muxer cannot both delay a track and trim the encoder
  // priming, so delay the sound inside the track instead.
  double audio_t0_s = 0.0;

  // MOV/MP4: put the index ('moov') before the media data, as streaming copies have it.
  bool faststart = false;

  // Container tags, e.g. {"com.apple.quicktime.make", "Apple"} (written as mdta keys in MOV).
  std::vector<std::pair<std::string, std::string>> metadata;

  void Check() const;
};

class ClipWriter {
 public:
  // The container follows the extension of `path` (.mov, .mp4, .m4v, .mkv).
  ClipWriter(const std::filesystem::path& path, const ClipWriterOptions& options);
  ~ClipWriter();
  ClipWriter(const ClipWriter&) = delete;
  ClipWriter& operator=(const ClipWriter&) = delete;

  // Encodes a BGR (CV_8UC3) frame of width×height at `pts_s`, rounded to the nearest tick of
  // the time base. PTS must increase. Returns the time actually written (the rounded one).
  double WriteVideoFrame(const cv::Mat& bgr, double pts_s);
  // The same with the PTS given in ticks of the time base.
  void WriteVideoFrameTicks(const cv::Mat& bgr, int64_t pts_ticks);

  // Appends `frames` interleaved float samples (channels per frame) in [-1, 1]; audio is
  // contiguous from audio_t0_s.
  void WriteAudio(const float* interleaved, int64_t frames);
  void WriteAudio(const std::vector<float>& interleaved);

  // Flushes the encoders, writes the trailer and moves the file into place.
  void Finish();

  const std::filesystem::path& path() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace avd::media
