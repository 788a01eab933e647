// What moves against a still camera: a background from the clip's first frames (recordings start
// before the throw) and, per frame, the pixels that differ from it.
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
  explicit Foreground(const std::vector<cv::Mat>& frames, const ForegroundOptions& options = {});
  // 0/255 mask of `frame`'s foreground.
  cv::Mat Mask(const cv::Mat& frame) const;
  const cv::Mat& background() const { return background_; }
  const ForegroundOptions& options() const { return o_; }

 private:
  ForegroundOptions o_;
  cv::Mat background_;
};

// Connected components of a 0/255 mask with at least `min_area` pixels; `labels` (CV_32S) when
// asked.
std::vector<Blob> Blobs(const cv::Mat& mask, int min_area, cv::Mat* labels = nullptr);

double MaskIoU(const cv::Mat& a, const cv::Mat& b);

}  // namespace avd::pipeline
