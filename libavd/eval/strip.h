// An event strip (issue 16; docs/eval.md, "Report page"): one PNG that shows an event as a
// researcher checks it by eye (paper Figs. 6-7). Top: the frames around the contact, all cropped
// by one window around the object, its mask outline in each, and the object's mask-centroid path
// fitted before and after the contact (constant acceleration, as between I_e and I_s the ms level
// assumes). Below, on one time axis: a ruler with one band per time mark (predicted and true
// T_video, predicted and true T_audio, T_video + t_hw where a sound from 0 m would arrive), the
// centroid height against time with the two fits, and the audio waveform with its envelope.
// Last, the text lines (ranges, why an event was missed or a prediction unmatched).
//
// Every mark's pixel column is returned with the axis mapping, as the strip's metadata
// (events/NAME.json): a reader checks a mark against events.csv without reading pixels, and a
// test reads the pixels at those columns back.
#pragma once

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

namespace avd::eval {

// The kinds of time marks, each with its own ruler band and colour.
enum class MarkKind { kVideoPred, kVideoTrue, kAudioPred, kAudioTrue, kOffset };
const char* MarkName(MarkKind kind);  // "t_video_pred", "t_video_true", ... "t_offset"
cv::Scalar MarkColor(MarkKind kind);  // BGR, as drawn

struct StripMark {
  MarkKind kind = MarkKind::kVideoPred;
  double t_s = 0;  // on the clip's clocks (video PTS, audio after its start), seconds
};

struct StripInput {
  std::string title;               // first line: sequence, event, material
  std::vector<std::string> lines;  // below the plots: ranges, status, reason
  // The frames shown (k before the contact and k after, in order), 8-bit RGB, with their PTS and
  // index in the sequence, and the object's mask in each (8-bit, nonzero inside; empty: none).
  std::vector<cv::Mat> frames_rgb;
  std::vector<double> frame_t_s;
  std::vector<int> frame_index;
  std::vector<cv::Mat> masks;
  int contact_e = -1, contact_s = -1;  // positions of I_e and I_s among the frames; -1: none
  // The object's mask centroids over more frames than are shown (for the fits): time, x, y in
  // the frames' pixels. The pre fit uses the points up to I_e, the post fit those from I_s.
  std::vector<cv::Point3d> centroids;  // (t_s, x_px, y_px)
  double t_split_s = 0;                // where pre ends and post begins (T̂_video, or the truth's)
  std::vector<float> audio;            // the whole track (mono)
  double audio_t0_s = 0;               // the time of audio[0]
  int audio_rate = 0;
  std::vector<StripMark> marks;
};

struct StripOptions {
  int tile_px = 112;        // each frame's tile
  int min_width_px = 896;   // the axis is at least this wide
  double margin_s = 0.010;  // before the first and after the last thing on the axis
  double max_span_s = 1.0;  // the axis never spans more (a sound far from its contact is cut)
};

// The times on a strip's axis: from its first frame or mark to its last, at most
// options.max_span_s (lo > hi when it has neither).
std::pair<double, double> StripTimeSpan(const StripInput& input, const StripOptions& options = {});
// The audio a strip shows: its time span and a 0.1 s margin either side.
std::pair<double, double> StripAudioSpan(const StripInput& input, const StripOptions& options = {});

// Draws the strip (BGR) and returns its metadata: {"width", "height", "axis": {"t0_s",
// "px_per_s", "x0_px", "ruler_y_px": {mark name: band centre row}}, "marks": [{"name", "t_s",
// "x_px", "drawn"}], "frames": [{"index", "t_s", "tile_x_px"}]}. x_px = round(x0 + (t - t0) *
// px_per_s); a mark outside the axis is listed with "drawn": false.
nlohmann::json RenderStrip(const StripInput& input, cv::Mat* out_bgr,
                           const StripOptions& options = {});

// An 8-bit BGR image as PNG bytes (RGB, the Sub filter on every row, deflated by libdeflate at
// level 1): ~4x faster than OpenCV's libpng path (8 ms a strip here, mostly its row filtering),
// which made the strips 10 % of an `avd-eval run`.
std::string EncodePng(const cv::Mat& bgr);

}  // namespace avd::eval
