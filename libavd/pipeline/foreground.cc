#include "libavd/pipeline/foreground.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "libavd/core/error.h"
#include "libavd/core/parallel.h"
#include "libavd/core/stats.h"
#include "libavd/pipeline/sequence.h"

namespace avd::pipeline {

void ForegroundOptions::Check() const {
  constexpr const char* kOptions = "pipeline.foreground";
  CheckOption(background_fraction > 0 && background_fraction <= 1, kOptions,
              "background_fraction must lie in (0, 1]");
  CheckOption(min_background_frames >= 1 && max_background_frames >= min_background_frames,
              kOptions, "bad background frame counts");
  CheckOption(threshold > 0 && threshold < 255, kOptions, "threshold must lie in (0, 255)");
  CheckOption(absorb_still_s >= 0 && absorb_step_s > 0 && min_absorb_px >= 1, kOptions,
              "bad absorb options (absorb_still_s >= 0, absorb_step_s > 0, min_absorb_px >= 1)");
}

Foreground::Foreground(const std::vector<cv::Mat>& frames, const ForegroundOptions& options,
                       const std::vector<double>& pts_s, int threads)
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
  cv::Mat background(f0.size(), f0.type());
  const size_t total = f0.total() * f0.elemSize();
  uint8_t* out = background.ptr<uint8_t>();
  // Per byte, the median of the n frames' values: in contiguous chunks side by side.
  ParallelChunks(total, threads, [&](size_t begin, size_t end) {
    std::vector<uint8_t> vals(static_cast<size_t>(n));
    for (size_t i = begin; i < end; ++i) {
      for (int k = 0; k < n; ++k) vals[static_cast<size_t>(k)] = ptrs[static_cast<size_t>(k)][i];
      out[i] = UpperMedian(vals);
    }
  });
  snapshots_.emplace_back(0, background);
  Absorb(frames, pts_s);
}

cv::Mat MaxChannelDiff(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat diff;
  cv::absdiff(a, b, diff);
  if (diff.channels() == 1) return diff;
  std::vector<cv::Mat> ch;
  cv::split(diff, ch);
  cv::Mat out = ch[0];
  for (size_t c = 1; c < ch.size(); ++c) out = cv::max(out, ch[c]);
  return out;
}

namespace {
// A blob seen at one look and for how many looks in a row it has kept its box.
struct StillBlob {
  cv::Rect box;
  int looks = 1;
};

bool SameBox(const cv::Rect& a, const cv::Rect& b, int tol) {
  return std::abs(a.x - b.x) <= tol && std::abs(a.y - b.y) <= tol &&
         std::abs(a.br().x - b.br().x) <= tol && std::abs(a.br().y - b.br().y) <= tol;
}
}  // namespace

// Looks every absorb_step_s at the foreground against the background so far. A blob that keeps
// its box (within 1 % of the frame height) for absorb_still_s has come to rest — an object that
// settles may still spin in place — and joins the background whole, with the frame's pixels. A
// falling object's box moves at every look; a uniform object's unchanging interior is never
// taken for rest (its blob's box moves).
void Foreground::Absorb(const std::vector<cv::Mat>& frames, const std::vector<double>& pts_s) {
  if (o_.absorb_still_s <= 0 || pts_s.size() != frames.size() || frames.size() < 2) return;
  const double dt = MeanFrameInterval(pts_s);
  if (!(dt > 0)) return;
  const int step = std::max(1, static_cast<int>(std::lround(o_.absorb_step_s / dt)));
  const int need =
      std::max(2, 1 + static_cast<int>(std::ceil(o_.absorb_still_s / (step * dt) - 1e-9)));
  const int tol = std::max(2, static_cast<int>(std::lround(0.01 * frames[0].rows)));
  const cv::Mat halo = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(3, 3));
  cv::Mat bg = snapshots_.front().second;
  std::vector<StillBlob> before;
  for (size_t i = 0; i < frames.size(); i += static_cast<size_t>(step)) {
    const cv::Mat& f = frames[i];
    cv::Mat labels;
    const std::vector<Blob> blobs = Blobs(Clean(MaxChannelDiff(f, bg)), o_.min_absorb_px, &labels);
    std::vector<StillBlob> now;
    cv::Mat rest;
    for (const Blob& bl : blobs) {
      StillBlob sb{bl.box, 1};
      for (const StillBlob& p : before) {
        if (SameBox(p.box, bl.box, tol)) sb.looks = std::max(sb.looks, p.looks + 1);
      }
      if (sb.looks < need) {
        now.push_back(sb);
        continue;
      }
      if (rest.empty()) rest = cv::Mat::zeros(f.size(), CV_8U);
      rest.setTo(255, labels == bl.label);
    }
    before = std::move(now);
    if (rest.empty()) continue;
    cv::dilate(rest, rest, halo);  // the object's soft edge with it
    bg = bg.clone();               // the snapshots before keep theirs
    f.copyTo(bg, rest);
    snapshots_.emplace_back(static_cast<int>(i), bg);
  }
}

const cv::Mat& Foreground::BackgroundAt(int index) const {
  auto it = std::upper_bound(snapshots_.begin(), snapshots_.end(), index,
                             [](int i, const auto& snap) { return i < snap.first; });
  return it == snapshots_.begin() ? snapshots_.front().second : std::prev(it)->second;
}

cv::Mat Foreground::Mask(const cv::Mat& frame, int index) const {
  return Clean(MaxChannelDiff(frame, BackgroundAt(index)));
}

cv::Mat Foreground::Clean(const cv::Mat& diff) const {
  cv::Mat mask;
  cv::threshold(diff, mask, o_.threshold, 255, cv::THRESH_BINARY);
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

double BoxIoU(const cv::Rect& a, const cv::Rect& b) {
  const int inter = (a & b).area();
  const int uni = a.area() + b.area() - inter;
  return uni > 0 ? static_cast<double>(inter) / uni : 0.0;
}

double MaskIoU(const cv::Mat& a, const cv::Mat& b) {
  if (a.empty() || b.empty() || a.size() != b.size()) return 0.0;
  const int inter = cv::countNonZero(a & b);
  const int uni = cv::countNonZero(a | b);
  return uni > 0 ? static_cast<double>(inter) / uni : 0.0;
}

}  // namespace avd::pipeline
