// What the media layer hands out: frames with their own PTS, audio with the time of its first
// sample. All times are seconds on the container clock (design §3): what FFmpeg reports after
// edit lists, priming and skip_samples are applied.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace avd::media {

// A rational time base, e.g. {1, 600} for iPhone video.
struct TimeBase {
  int num = 1;
  int den = 600;
  double seconds(int64_t ticks) const { return static_cast<double>(ticks) * num / den; }
  std::string str() const { return std::to_string(num) + "/" + std::to_string(den); }
};

struct VideoFrame {
  cv::Mat image;       // CV_8UC3 BGR (or CV_8UC1 gray), after crop/scale/rotation
  int64_t pts = 0;     // presentation timestamp in the stream's time base
  double pts_s = 0.0;  // the same in seconds
  int64_t index = -1;  // position in presentation order
  bool key = false;    // a keyframe (the decoder says so)
  // The container and FFmpeg gave this frame no time at all (seen on the last B-frame of some
  // AVI files); pts is then the previous frame's plus the previous interval.
  bool pts_estimated = false;
};

// One timestamp of the video stream, known without decoding (see ScanVideoTimestamps).
struct FrameTimestamp {
  int64_t pts = 0;
  double pts_s = 0.0;
  bool key = false;
  bool pts_estimated = false;  // see VideoFrame::pts_estimated
};

// What a decoder reported damaged while reading a stream (flipped bits, a cut in the data): frames
// it concealed errors in, whose pixels or samples are partly invented, and packets it could not
// decode at all, whose frame is missing (audio keeps its clock: silence fills the gap). A clean
// clip has none; a contact timed on invented pixels is wrong, so callers count and refuse.
struct DecodeDamage {
  int64_t damaged_frames = 0;   // decoded with errors concealed (decode_error_flags, corrupt)
  int64_t refused_packets = 0;  // the decoder rejected the packet (no frame from it)
  std::string first;            // the first problem, with its time or byte position
  int64_t total() const { return damaged_frames + refused_packets; }
  bool clean() const { return total() == 0; }
  void Add(const DecodeDamage& o) {
    damaged_frames += o.damaged_frames;
    refused_packets += o.refused_packets;
    if (first.empty()) first = o.first;
  }
};

struct AudioBuffer {
  std::vector<float> samples;  // interleaved, `channels` per frame
  int sample_rate_hz = 0;
  int channels = 0;
  double t0_s = 0.0;  // time of samples[0] on the container clock

  int64_t frames() const {
    return channels > 0 ? static_cast<int64_t>(samples.size()) / channels : 0;
  }
  double duration_s() const {
    return sample_rate_hz > 0 ? static_cast<double>(frames()) / sample_rate_hz : 0.0;
  }
  // Time of sample frame `i`.
  double TimeOf(double i) const { return t0_s + i / sample_rate_hz; }
};

}  // namespace avd::media
