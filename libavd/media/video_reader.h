// Video decoding with exact per-frame timestamps and exact random access (design §3).
#pragma once

#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "libavd/media/types.h"

namespace avd::media {

// kRgb: what training code (PyTorch, h5py readers) expects; kBgr: OpenCV's own order.
enum class PixelFormat { kBgr, kRgb, kGray };

struct VideoReaderOptions {
  // Region of the coded picture to keep, in source pixels; empty keeps the whole frame.
  cv::Rect crop;
  // Output size after cropping; 0 keeps the source size. Setting only one of them keeps the
  // aspect ratio.
  int width = 0;
  int height = 0;
  PixelFormat pixel_format = PixelFormat::kBgr;
  // Rotate frames by the stream's display matrix (iPhone portrait clips carry -90°). Off by
  // default: timing does not care, and crop coordinates then stay in coded pixels.
  bool apply_rotation = false;
  // Decoder threads; 0 lets FFmpeg choose.
  int threads = 0;
  // Colour output scaled down from 4:2:0: scale the Y, U and V planes to the output size first
  // (2x2 boxes, then bilinear), then convert: a fifth of swscale's one area pass at 720p -> 480
  // wide, within 0.6 of a level of its pixels down to a third of the source, blurrier below.
  bool scale_in_yuv = false;
  // Skip H.264's in-loop deblocking (AVCodecContext::skip_loop_filter = AVDISCARD_ALL): ~14 %
  // less decoding on a 720p 240 fps clip. The block edges stay, and later frames predict from
  // unfiltered ones. Not what avd-eval clip does: measured on the seed-23 session's 160 clips at
  // its 480 px, 0.1 s less a clip, but the contact time's median error 0.404 -> 0.476 ms and
  // p90 1.36 -> 1.51 ms (2026-12-21): time is what the suite sells.
  bool skip_loop_filter = false;

  void Check() const;
};

// A frame size scaled down so that neither side exceeds max_side_px, both sides even (4:2:0
// output); the size itself when it fits or max_side_px is 0. The analysis size of avd-eval clip.
cv::Size FitWithin(int width, int height, int max_side_px);

struct VideoStreamInfo {
  int stream_index = -1;
  std::string codec;
  int width = 0;  // coded size
  int height = 0;
  int rotation_deg = 0;  // display rotation (counter-clockwise, as ffprobe prints it)
  TimeBase time_base;
  double nominal_fps = 0.0;  // avg_frame_rate from the container
  double start_s = 0.0;      // stream start time (first PTS)
};

// Timestamps of every frame in presentation order, from the demuxer's packets without decoding
// (packets flagged for discard by an edit list are left out). Falls back to decoding when the
// container has no per-packet PTS (e.g. AVI), using FFmpeg's best-effort timestamps.
std::vector<FrameTimestamp> ScanVideoTimestamps(const std::string& path);
// The video stream's duration as the container states it (s; 0 when it states none): the
// header alone, no packet read. Whether a clip is minutes long, before scanning its packets.
double ContainerVideoDurationS(const std::string& path);

class VideoReader {
 public:
  explicit VideoReader(const std::string& path, const VideoReaderOptions& options = {});
  ~VideoReader();
  VideoReader(const VideoReader&) = delete;
  VideoReader& operator=(const VideoReader&) = delete;

  const VideoStreamInfo& info() const;
  const std::string& path() const;

  // Changes crop, size, pixel format or rotation for the frames still to come (e.g. a crop
  // computed from info()); the decoder is kept. Threads cannot change once opened.
  void SetOutput(const VideoReaderOptions& options);

  // Decodes the next frame in presentation order; false at the end of the stream.
  bool Read(VideoFrame* frame);
  // The same into the caller's pixels: `into` must have the output's size and type (a slot of a
  // caller's arena: many frames kept without a fresh allocation, and its page faults, each);
  // frame->image is `into` afterwards. A frame of another size or type is refused (avd::Error).
  bool Read(VideoFrame* frame, const cv::Mat& into);

  // Makes the next Read() return the first frame whose PTS is at or after `t_s` (to within half
  // a time-base tick): seeks to the keyframe before it and decodes forward to the exact frame.
  void Seek(double t_s);
  // Makes the next Read() return the first frame whose PTS is at or after `t_s` by decoding on
  // from where the reader is, the frames before dropped unconverted: no seek in the file and no
  // flush of the decoder's threads, so cheaper than Seek() for a target a few keyframe
  // intervals ahead (a long recording's next window). A target at or before the last frame
  // decoded, or before any was, is a Seek().
  void SkipTo(double t_s);
  // Seek(t_s) + Read().
  bool ReadAt(double t_s, VideoFrame* frame);
  // The frame at presentation index `index` (0-based), via the timestamp table.
  bool ReadIndex(int64_t index, VideoFrame* frame);

  // Every frame's timestamp (ScanVideoTimestamps, computed once on first use).
  const std::vector<FrameTimestamp>& Timestamps();
  // The table of this same file, scanned once elsewhere: the readers of a long recording's
  // windows share one instead of each reading every packet again (0.15 s and 8 MB for 10 minutes
  // at 240 fps).
  void UseTimestamps(std::shared_ptr<const std::vector<FrameTimestamp>> table);

  // What the decoder reported damaged so far. A packet the decoder refuses is skipped (its frame
  // is missing, as FFmpeg's own tools do) rather than ending the read; frames are counted as
  // decoded, so after a Seek a frame decoded again is counted again.
  const DecodeDamage& damage() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace avd::media
