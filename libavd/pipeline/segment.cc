#include "libavd/pipeline/segment.h"

#include <algorithm>
#include <opencv2/imgproc.hpp>

#include "libavd/core/error.h"
#include "libavd/pipeline/depth.h"

namespace avd::pipeline {

void SegmentOptions::Check() const {
  pipeline.Check();
  CheckOption(gate_frac > 0 && min_area_px >= 1 && max_area_ratio > 1 && same_object_iou > 0 &&
                  same_object_iou <= 1,
              "pipeline.segment",
              "bad options (gate_frac > 0, min_area_px >= 1, max_area_ratio > 1, "
              "same_object_iou in (0, 1])");
}

namespace {
// The blob of frame `i` that continues `last` (0/255): most overlap, else the nearest centroid
// within the gate; its area within the ratio of `ref_area`. Empty when none does.
cv::Mat Follow(const Sequence& seq, const Foreground& fg, const SegmentOptions& o, int i,
               const cv::Mat& last, int ref_area) {
  cv::Mat labels;
  const std::vector<Blob> blobs =
      Blobs(fg.Mask(seq.frames[static_cast<size_t>(i)], i), o.min_area_px, &labels);
  if (blobs.empty()) return {};
  // Pixels of the last mask under each component label.
  int top = 0;
  for (const Blob& b : blobs) top = std::max(top, b.label);
  std::vector<int> under(static_cast<size_t>(top) + 1, 0);
  for (int y = 0; y < labels.rows; ++y) {
    const int* l = labels.ptr<int>(y);
    const uint8_t* m = last.ptr<uint8_t>(y);
    for (int x = 0; x < labels.cols; ++x) {
      if (m[x] != 0 && l[x] > 0 && l[x] <= top) ++under[static_cast<size_t>(l[x])];
    }
  }
  std::vector<int> overlap(blobs.size(), 0);
  for (size_t b = 0; b < blobs.size(); ++b) overlap[b] = under[static_cast<size_t>(blobs[b].label)];
  const cv::Moments mo = cv::moments(last, true);
  const cv::Point2d c_last(mo.m10 / std::max(mo.m00, 1.0), mo.m01 / std::max(mo.m00, 1.0));
  const double gate = std::max(o.gate_frac * seq.frames[0].rows, 12.0);
  int best = -1;
  double best_key = 0;
  for (size_t b = 0; b < blobs.size(); ++b) {
    const double ratio = static_cast<double>(blobs[b].area) / std::max(ref_area, 1);
    if (ratio > o.max_area_ratio || ratio * o.max_area_ratio < 1) continue;
    // Overlap first (any overlap beats any distance), then nearness.
    const double d = cv::norm(blobs[b].centroid - c_last);
    const double key = overlap[b] > 0 ? 1e9 + overlap[b] : (d <= gate ? gate - d : -1);
    if (key >= 0 && (best < 0 || key > best_key)) {
      best = static_cast<int>(b);
      best_key = key;
    }
  }
  if (best < 0) return {};
  cv::Mat out;
  cv::compare(labels, blobs[static_cast<size_t>(best)].label, out, cv::CMP_EQ);
  return out;
}

// The object lying where it came to rest after frame `i0`: what still differs, inside its last
// mask, from the background in force before it joined it (Foreground absorbs a still object, so
// its own mask loses it). Empty once less than half of it is there (it was taken away).
cv::Mat AtRest(const Sequence& seq, const Foreground& fg, int i0, int i, const cv::Mat& rest) {
  cv::Mat diff = MaxChannelDiff(seq.frames[static_cast<size_t>(i)], fg.BackgroundAt(i0));
  cv::Mat m = diff > fg.options().threshold;
  cv::bitwise_and(m, rest, m);
  if (2 * cv::countNonZero(m) < cv::countNonZero(rest)) return {};
  return m;
}

// The seed's blob at its I_e: the event's own mask when the frame level gave one.
cv::Mat SeedMask(const Sequence& seq, const Foreground& fg, const Event& e) {
  if (!e.mask.empty() && cv::countNonZero(e.mask) > 0) return e.mask > 0;
  cv::Mat box = cv::Mat::zeros(seq.frames[0].size(), CV_8U);
  box(e.bbox & cv::Rect(0, 0, box.cols, box.rows)).setTo(255);
  cv::Mat m;
  cv::bitwise_and(fg.Mask(seq.frames[static_cast<size_t>(e.frame_e)], e.frame_e), box, m);
  return m;
}

// Whether the sound of `e` fits a contact `range_m` away with a device offset the uncalibrated
// pipeline allows (calibrated: within 10 ms of the calibration's offset).
bool FitsRange(const Event& e, const Sequence& seq, const Calibration& cal,
               const PipelineOptions& o, double range_m) {
  if (!std::isfinite(range_m)) return true;
  const double t_hw = OffsetFor(e.t_video_s, e.t_audio_s, range_m, seq.temperature_c);
  if (cal.calibrated) return std::abs(t_hw - cal.For(seq.device, seq.material)) <= 0.01;
  return t_hw >= o.uncalibrated_t_hw_min_s && t_hw <= o.uncalibrated_t_hw_max_s;
}
}  // namespace

Segmentation SegmentObject(const Sequence& seq, const Calibration& calibration,
                           const SegmentOptions& o, double known_range_m) {
  o.Check();
  Segmentation s;
  PipelineResult r = Pipeline(o.pipeline).RunAll(seq, calibration, {o.interp})[o.interp];
  if (r.events.empty()) return s;
  const Event& seed =
      *std::max_element(r.events.begin(), r.events.end(),
                        [](const Event& a, const Event& b) { return a.confidence < b.confidence; });
  const Foreground fg(seq.frames, o.pipeline.foreground, seq.pts_s);
  const int n = static_cast<int>(seq.frames.size());
  std::vector<cv::Mat> m255(static_cast<size_t>(n));
  const cv::Mat start = SeedMask(seq, fg, seed);
  const int ref_area = cv::countNonZero(start);
  if (ref_area == 0) return s;
  m255[static_cast<size_t>(seed.frame_e)] = start;
  for (int step : {-1, 1}) {
    cv::Mat last = start;
    int i = seed.frame_e + step;
    for (; i >= 0 && i < n; i += step) {
      cv::Mat next = Follow(seq, fg, o, i, last, ref_area);
      if (next.empty()) break;
      m255[static_cast<size_t>(i)] = next;
      last = std::move(next);
    }
    if (step < 0) continue;
    // Lost going forwards: at rest (absorbed), or gone. At rest, it stays where it lies.
    const int i0 = i - 1;
    for (; i < n; ++i) {
      cv::Mat still = AtRest(seq, fg, i0, i, last);
      if (still.empty()) break;
      m255[static_cast<size_t>(i)] = still;
    }
  }
  for (Event& e : r.events) {
    const cv::Mat& tm = m255[static_cast<size_t>(e.frame_e)];
    const cv::Mat em = e.mask.empty() ? cv::Mat() : e.mask > 0;
    const double iou = tm.empty()   ? 0.0
                       : em.empty() ? BoxIoU(e.bbox, cv::boundingRect(tm))
                                    : MaskIoU(em, tm);
    if ((&e != &seed && iou < o.same_object_iou) ||
        !FitsRange(e, seq, calibration, o.pipeline, known_range_m)) {
      ++s.dropped_events;
      continue;
    }
    s.events.push_back(std::move(e));
  }
  s.masks.resize(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    const cv::Mat& m = m255[static_cast<size_t>(i)];
    if (!m.empty()) s.masks[static_cast<size_t>(i)] = m / 255;
  }
  return s;
}

}  // namespace avd::pipeline
