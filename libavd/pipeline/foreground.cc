#include "libavd/pipeline/foreground.h"

#include <algorithm>
#include <opencv2/imgproc.hpp>

#include "libavd/core/error.h"
#include "libavd/core/stats.h"

namespace avd::pipeline {

void ForegroundOptions::Check() const {
  constexpr const char* kOptions = "pipeline.foreground";
  CheckOption(background_fraction > 0 && background_fraction <= 1, kOptions,
              "background_fraction must lie in (0, 1]");
  CheckOption(min_background_frames >= 1 && max_background_frames >= min_background_frames,
              kOptions, "bad background frame counts");
  CheckOption(threshold > 0 && threshold < 255, kOptions, "threshold must lie in (0, 255)");
}

Foreground::Foreground(const std::vector<cv::Mat>& frames, const ForegroundOptions& options)
    : o_(options) {
  o_.Check();
  if (frames.empty()) throw Error("pipeline.foreground", "no frames");
  const int avail = static_cast<int>(frames.size());
  const int span = std::clamp(static_cast<int>(avail * o_.background_fraction),
                              std::min(avail, o_.min_background_frames), avail);
  const int n = std::min(span, o_.max_background_frames);
  std::vector<const uint8_t*> ptrs;
  for (int k = 0; k < n; ++k) {
    const int idx = n == 1 ? 0 : static_cast<int>(static_cast<int64_t>(k) * (span - 1) / (n - 1));
    ptrs.push_back(frames[static_cast<size_t>(idx)].ptr<uint8_t>());
  }
  const cv::Mat& f0 = frames[0];
  background_.create(f0.size(), f0.type());
  const size_t total = f0.total() * f0.elemSize();
  std::vector<uint8_t> vals(static_cast<size_t>(n));
  uint8_t* out = background_.ptr<uint8_t>();
  for (size_t i = 0; i < total; ++i) {
    for (int k = 0; k < n; ++k) vals[static_cast<size_t>(k)] = ptrs[static_cast<size_t>(k)][i];
    out[i] = UpperMedian(vals);
  }
}

cv::Mat Foreground::Mask(const cv::Mat& frame) const {
  cv::Mat diff;
  cv::absdiff(frame, background_, diff);
  cv::Mat gray;
  if (diff.channels() == 3) {
    std::vector<cv::Mat> ch;
    cv::split(diff, ch);
    gray = cv::max(cv::max(ch[0], ch[1]), ch[2]);
  } else {
    gray = diff;
  }
  cv::Mat mask;
  cv::threshold(gray, mask, o_.threshold, 255, cv::THRESH_BINARY);
  if (o_.open_px > 1) {
    cv::morphologyEx(
        mask, mask, cv::MORPH_OPEN,
        cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(o_.open_px, o_.open_px)));
  }
  if (o_.close_px > 1) {
    cv::morphologyEx(
        mask, mask, cv::MORPH_CLOSE,
        cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(o_.close_px, o_.close_px)));
  }
  return mask;
}

std::vector<Blob> Blobs(const cv::Mat& mask, int min_area, cv::Mat* labels_out) {
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
  std::vector<Blob> out;
  for (int i = 1; i < n; ++i) {
    const int area = stats.at<int>(i, cv::CC_STAT_AREA);
    if (area < min_area) continue;
    Blob b;
    b.label = i;
    b.area = area;
    b.box = cv::Rect(stats.at<int>(i, cv::CC_STAT_LEFT), stats.at<int>(i, cv::CC_STAT_TOP),
                     stats.at<int>(i, cv::CC_STAT_WIDTH), stats.at<int>(i, cv::CC_STAT_HEIGHT));
    b.centroid = cv::Point2d(centroids.at<double>(i, 0), centroids.at<double>(i, 1));
    b.bottom_y = b.box.y + b.box.height - 1;
    out.push_back(b);
  }
  if (labels_out) *labels_out = labels;
  return out;
}

double MaskIoU(const cv::Mat& a, const cv::Mat& b) {
  if (a.empty() || b.empty() || a.size() != b.size()) return 0.0;
  const int inter = cv::countNonZero(a & b);
  const int uni = cv::countNonZero(a | b);
  return uni > 0 ? static_cast<double>(inter) / uni : 0.0;
}

}  // namespace avd::pipeline
