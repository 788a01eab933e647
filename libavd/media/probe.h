// The timing facts of a clip, as avd-probe shows them: per-stream start, every frame's PTS,
// audio priming, VFR, device (design §1).
#pragma once

#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "libavd/media/types.h"

namespace avd::media {

struct ProbeOptions {
  bool frames = false;  // keep every video frame's timestamp in the result
  // Decode every video frame to count the decoder's damage reports (about the cost of
  // `ffmpeg -i clip -f null -`); off, only the container and the audio are read.
  bool decode = true;
};

struct VideoProbe {
  int stream_index = -1;
  std::string codec;
  std::string profile;
  int width = 0;
  int height = 0;
  std::string pix_fmt;
  int rotation_deg = 0;
  TimeBase time_base;
  double fps_nominal = 0.0;   // avg_frame_rate
  double fps_r = 0.0;         // r_frame_rate (FFmpeg's guess of the base rate)
  double fps_measured = 0.0;  // (frames - 1) / (last PTS - first PTS)
  bool vfr = false;           // frame durations are not all equal
  double frame_duration_min_s = 0.0;
  double frame_duration_max_s = 0.0;
  int64_t frames = 0;
  int64_t key_frames = 0;
  int64_t estimated_pts_frames = 0;  // frames with no timestamp at all (extrapolated)
  double start_s = 0.0;              // first frame's PTS
  double end_s = 0.0;                // last frame's PTS
  double duration_s = 0.0;
  int64_t bit_rate = 0;
  std::vector<FrameTimestamp> timestamps;  // only with ProbeOptions::frames
  bool decoded = false;                    // every frame was decoded (ProbeOptions::decode)
  int64_t decoded_frames = 0;
  DecodeDamage damage;  // what the decoder reported while doing so
};

struct AudioProbe {
  int stream_index = -1;
  std::string codec;
  std::string profile;
  int sample_rate_hz = 0;
  int channels = 0;
  std::string channel_layout;
  TimeBase time_base;
  double start_s = 0.0;  // time of the first sample after edit lists, priming, skip_samples
  int64_t samples = 0;   // decoded sample frames
  double duration_s = 0.0;
  int64_t first_packet_pts = 0;
  int64_t skip_start_samples = 0;  // priming dropped by the decoder
  int64_t skip_end_samples = 0;
  int64_t edit_trim_end_samples = 0;  // padding after the edit list's end, dropped
  int initial_padding = 0;
  int64_t gap_samples = 0;
  int64_t bit_rate = 0;
  DecodeDamage damage;  // the audio is always decoded whole
};

struct ProbeResult {
  std::string path;
  int64_t size_bytes = 0;
  std::string format;  // FFmpeg demuxer names, "mov,mp4,m4a,3gp,3g2,mj2"
  std::string format_long;
  double duration_s = 0.0;
  int64_t bit_rate = 0;
  std::map<std::string, std::string> tags;  // container tags
  std::string make, model, software, creation_date, location;
  std::optional<VideoProbe> video;
  std::optional<AudioProbe> audio;
  std::vector<std::string> warnings;

  // Damage of both streams, added up.
  int64_t decode_errors() const;

  // Audio start minus video start, when both exist.
  std::optional<double> av_offset_s() const;
};

// Reads the clip's facts: video timestamps from the demuxer (no decode), audio fully decoded
// (its exact sample count and first-sample time). Errors: unreadable, truncated or non-media
// files, undecodable streams. A missing audio or video stream is a warning, not an error.
ProbeResult Probe(const std::string& path, const ProbeOptions& options = {});

// The JSON form avd-probe --json prints (schemas/probe.schema.json).
nlohmann::json ProbeToJson(const ProbeResult& result, bool with_frames);

}  // namespace avd::media
