// The report folder: report.json (schemas/report.schema.json), report.md in the paper's table
// layouts, events.csv (one row per event).
#pragma once

#include <filesystem>
#include <string>

#include "libavd/core/output.h"
#include "libavd/eval/predictions.h"
#include "libavd/eval/report_page.h"
#include "libavd/eval/score.h"

namespace avd::eval {

// The Markdown report (Table III, Table IV, per material, temporal errors, missed events).
std::string ReportMarkdown(const nlohmann::json& report);

// What a report folder is recognised by (core/output.h): only a previous report is replaced.
const OutputKind& ReportOutputKind();

// Writes report.json, report.md, events.csv and, when given, predictions.jsonl into a fresh folder
// staged beside `dir` and swaps it in whole: an interrupted run leaves the previous report and its
// predictions together as they were. `dir` must be new, empty or a previous report.
// `notes` (avd-eval run): the pipeline's notes per sequence, as notes.jsonl. `page`: also the
// report page, index.html and its strips in events/ (eval/report_page.h).
void WriteReport(const std::filesystem::path& dir, const ScoreResult& result,
                 const std::vector<Prediction>* predictions = nullptr,
                 const std::vector<nlohmann::json>* notes = nullptr,
                 const PageOptions* page = nullptr);

}  // namespace avd::eval
