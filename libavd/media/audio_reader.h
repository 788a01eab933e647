// Audio decoding to float32 with the exact time of the first sample (design §3).
#pragma once

#include <cstdint>
#include <memory>
#include <string>

#include "libavd/media/types.h"

namespace avd::media {

struct AudioReaderOptions {
  // Output rate; 0 keeps the native rate. Resampling (swresample) keeps time: output sample k
  // lies at t0_s + k / rate, the filter delay is compensated.
  int sample_rate_hz = 0;
  // Average all channels into one.
  bool mono = false;

  void Check() const;
};

struct AudioStreamInfo {
  int stream_index = -1;
  std::string codec;
  std::string profile;     // "LC" for AAC-LC
  int sample_rate_hz = 0;  // native rate
  int channels = 0;
  std::string channel_layout;
  TimeBase time_base;
  int64_t first_packet_pts = 0;  // before priming is skipped (negative when an edit list hides it)
  int64_t skip_start_samples = 0;  // priming dropped at the start (AV_PKT_DATA_SKIP_SAMPLES)
  int64_t skip_end_samples = 0;    // padding dropped at the end
  int initial_padding = 0;         // codec parameters' initial_padding (where the demuxer sets it)
  int64_t edit_trim_end_samples = 0;  // decoded past the edit list's end (MOV/MP4), dropped
  int64_t gap_samples = 0;            // silence inserted where timestamps jumped forward
  int64_t overlap_samples = 0;        // samples dropped where timestamps ran backwards
  // Packets the decoder refused (skipped: their time is silence, the clock stays right) and
  // frames decoded with errors concealed.
  DecodeDamage damage;
};

// Decodes the best audio stream of any container FFmpeg reads (MOV, MP4, WAV, FLAC, ...).
// `info`, when given, receives the stream's facts.
AudioBuffer ReadAudio(const std::string& path, const AudioReaderOptions& options = {},
                      AudioStreamInfo* info = nullptr);

// The soundtrack of a long recording a block at a time, on ReadAudio's clock (priming skipped,
// gaps filled with silence, overlaps dropped, a MOV edit's end applied): memory holds a block
// and a second held back, not the track (10 min of 48 kHz floats is 115 MB). Mono (the
// channels averaged, as DownmixMono) at the native rate.
class AudioBlockReader {
 public:
  explicit AudioBlockReader(const std::string& path);
  ~AudioBlockReader();
  AudioBlockReader(const AudioBlockReader&) = delete;
  AudioBlockReader& operator=(const AudioBlockReader&) = delete;

  // The next `block_frames` samples (fewer at the end of the track) into `block`, its t0_s the
  // time of the first; false when none are left.
  bool Next(int64_t block_frames, AudioBuffer* block);
  // The stream's facts; the counts (damage, gaps, trims) complete once Next returned false.
  const AudioStreamInfo& info() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Resamples `in` to `rate_hz` with swresample, keeping t0_s (filter delay compensated).
AudioBuffer Resample(const AudioBuffer& in, int rate_hz);
// Averages the channels of `in` into one.
AudioBuffer DownmixMono(const AudioBuffer& in);

}  // namespace avd::media
