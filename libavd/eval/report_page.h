// The report page (issue 16; docs/eval.md, "Report page"): OUT/index.html beside report.json,
// one self-contained file (inline SVG figures, inline script, no network) with the tables of
// report.md, the paper's figures from this run (error against range with Table III's values as
// reference points, per-material boxes as Fig. 5, temporal-error CDFs per fps as Fig. 4, recall
// and precision per interpolation as Table IV) and a sortable table of every events.csv row that
// opens its event's strip (OUT/events/NAME.png, eval/strip.h). Strips are named by the row:
// SEQUENCE_EVENT for a truth event (one strip for every method, fps and interpolation: it marks
// the lead run's prediction, fbdepth at the highest fps with flow where run), SEQUENCE_fpK for
// the K-th unmatched prediction of the sequence in events.csv's order. The page only refers to
// files inside OUT/: it works wherever OUT/ is copied.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "libavd/eval/predictions.h"
#include "libavd/eval/score.h"
#include "libavd/eval/strip.h"
#include "libavd/pipeline/pipeline.h"

namespace avd::eval {

struct PageOptions {
  std::filesystem::path dataset;  // the split's frames and audio, for the strips
  std::string split;
  bool strips = true;    // false: the page without strips (its rows open nothing)
  int strip_frames = 4;  // k frames before the contact and k after in a strip
  int jobs = 0;          // strips drawn at once (0: one per core)
  void Check() const;
};

// The strip of each events.csv row (index into res.csv, header row 0 has none): its name.
std::vector<std::string> StripNames(const ScoreResult& res);

// Writes `dir`/events/*.png and *.json (the strips) and `dir`/index.html for the report `res`
// scored from `predictions` (their masks and t_hw; may be null: no masks on unmatched ones).
// Returns the number of strips drawn.
int WriteReportPage(const std::filesystem::path& dir, const ScoreResult& res,
                    const std::vector<Prediction>* predictions, const PageOptions& options);

// index.html itself (report_html.cc): `csv` is events.csv's rows (header first), `strip_names`
// each row's strip (StripNames); `strips`: the rows open them.
std::string ReportHtml(const nlohmann::json& report,
                       const std::vector<std::vector<std::string>>& csv,
                       const std::vector<std::string>& strip_names, bool strips);

// A clip's event as a strip (avd-eval clip --strip DIR): its frames around I_e/I_s with the
// event's mask at I_e, the audio, T̂_video, T_audio and T̂_video + t_hw; no truth.
StripInput ClipEventStrip(const pipeline::Sequence& seq, const pipeline::Event& event,
                          int strip_frames, const std::string& title);

// Renders `input` and writes `png` and its metadata beside it (same name, .json), each to a
// temporary name renamed into place.
nlohmann::json WriteStrip(const std::filesystem::path& png, const StripInput& input);

}  // namespace avd::eval
