// Scoring predictions against a dataset split's truth (paper §VI): depth metrics per distance
// bin and material (Table III, Fig. 5), event recall/precision (Table IV), temporal errors per
// fps (Fig. 4) where the truth has exact times, the ZED stereo baseline, and every missed event.
#pragma once

#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "libavd/dataset/event_record.h"
#include "libavd/eval/metrics.h"
#include "libavd/eval/predictions.h"

namespace avd::eval {

struct ScoreOptions {
  std::vector<double> bins_m = {10, 30};
  double iou_min = 0.5;          // an event is found when its mask (or box) overlaps this much
  double match_window_s = 0.05;  // predictions are paired with truth events this close in time
  // At a lower fps the true bracket is the pair of frames of the subsampled clip (every n-th
  // frame from the first) around the contact, as a pipeline at that fps sees it.
  // It is widened at each end by this share of its width: a frame whose exposure straddles the
  // contact shows both sides of it (half a 180-degree shutter's exposure is a quarter of the
  // frame interval), so either bracket next to it is right. report.json also gives the strict
  // counts (recall_strict, precision_strict).
  double bracket_slack_frac = 0.25;
  void Check() const;
};

// A truth event as scoring sees it: the dataset's record (`truth` when its exact times are
// known, false for a real recording's one event at the anchor, known by its range only) and
// what matching needs around it.
struct TruthEvent : dataset::EventRecord {
  double t_frame_e_s = 0, t_frame_s_s = 0;              // PTS of I_e and I_s
  bool Scorable() const { return audible && visible; }  // findable from the sequence alone
  cv::Mat mask;                                         // 0/255 at frame_e, empty when none
  std::map<int, cv::Mat> masks_near;  // 0/255 masks of the frames around the contact
  // Matched by time: truth, or a labeller's estimate (an augmented real recording's objects).
  bool timed = false;
};

struct SequenceTruth {
  std::string id;
  std::string material;
  double range_m = 0;  // lidar range of the anchor
  double zed_range_m = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> pts_s;  // frame PTS (for the bracket at lower fps); empty without truth
  // Synthetic truth; an augmented real recording's labelled events (estimated times, each with
  // its source's lidar range); else one event at the anchor (no times).
  std::vector<TruthEvent> events;
};

struct GroundTruth {
  std::string dataset, split;
  std::vector<SequenceTruth> sequences;
};

GroundTruth LoadGroundTruth(const std::filesystem::path& dataset_dir, const std::string& split);

// The whole report (schemas/report.schema.json): one group per method × fps × interp, plus the
// ZED baseline, plus the rows of events.csv.
struct ScoreResult {
  nlohmann::json report;
  std::vector<std::vector<std::string>> csv;  // header first
};

ScoreResult Score(const GroundTruth& truth, const std::vector<Prediction>& predictions,
                  const ScoreOptions& options);

}  // namespace avd::eval
