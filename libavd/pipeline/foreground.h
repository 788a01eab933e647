// What moves against a still camera: a background from the clip's first frames (recordings start
// before the throw) and, per frame, the pixels that differ from it. What comes to rest and stays
// (an object lying where it landed) joins the background after a while, so that the next object
// landing beside it is a blob of its own (several collisions in one clip, paper §V).
#pragma once

#include <opencv2/core.hpp>
#include <vector>

namespace avd::pipeline {

struct ForegroundOptions {
  double background_fraction =
      0.15;  // of the frames, from the start, whose median is the background
  int min_background_frames = 8;
  int max_background_frames = 24;
  int threshold = 24;  // grey levels on the largest channel difference
  int open_px = 3;     // removes isolated noise
  int close_px = 5;    // fills small holes
  // A foreground blob (of at least min_absorb_px) that keeps its box for absorb_still_s, looked
  // at every absorb_step_s, joins the background (each time, a copy of the background is kept).
  // 0: the background stays the first frames'.
  double absorb_still_s = 0.15;
  double absorb_step_s = 1.0 / 60;
  int min_absorb_px = 20;
  void Check() const;
};

struct Blob {
  cv::Rect box;
  cv::Point2d centroid;
  double bottom_y = 0;  // the lowest mask row (image y grows downwards)
  int area = 0;
  int label = 0;
};

class Foreground {
 public:
  // `pts_s` (one per frame) times the stillness; without them (or with absorb_still_s 0) the
  // background is the first frames' throughout. threads: the background's median side by side
  // (1: in turn; 0: one per hardware thread), the same background either way.
  explicit Foreground(const std::vector<cv::Mat>& frames, const ForegroundOptions& options = {},
                      const std::vector<double>& pts_s = {}, int threads = 1);
  // 0/255 mask of `frame`, frame `index` of the clip, against the background at that frame.
  cv::Mat Mask(const cv::Mat& frame, int index) const;
  // The background in force at frame `index` (the first frames' before any absorption).
  const cv::Mat& BackgroundAt(int index) const;
  // How many times something at rest joined the background.
  int absorptions() const { return static_cast<int>(snapshots_.size()) - 1; }
  const ForegroundOptions& options() const { return o_; }

 private:
  void Absorb(const std::vector<cv::Mat>& frames, const std::vector<double>& pts_s);
  cv::Mat Clean(const cv::Mat& diff) const;  // thresholded, opened, closed
  ForegroundOptions o_;
  // (first frame, background from it on), by frame; the first from frame 0.
  std::vector<std::pair<int, cv::Mat>> snapshots_;
};

// The largest channel difference of two images of one size (one channel: the difference).
cv::Mat MaxChannelDiff(const cv::Mat& a, const cv::Mat& b);

// Connected components of a 0/255 mask with at least `min_area` pixels; `labels` (CV_32S) when
// asked.
std::vector<Blob> Blobs(const cv::Mat& mask, int min_area, cv::Mat* labels = nullptr);

double MaskIoU(const cv::Mat& a, const cv::Mat& b);
double BoxIoU(const cv::Rect& a, const cv::Rect& b);  // 0 when both are empty

}  // namespace avd::pipeline
