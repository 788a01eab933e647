// The report folder: report.json (schemas/report.schema.json), report.md in the paper's table
// layouts, events.csv (one row per event).
#pragma once

#include <filesystem>
#include <string>

#include "libavd/eval/score.h"

namespace avd::eval {

// The Markdown report (Table III, Table IV, per material, temporal errors, missed events).
std::string ReportMarkdown(const nlohmann::json& report);

// Writes the three files into `dir` (created; each written through a temporary file).
void WriteReport(const std::filesystem::path& dir, const ScoreResult& result);

}  // namespace avd::eval
