#include "libavd/eval/report.h"

#include <cmath>
#include <cstdio>
#include <sstream>

#include "libavd/core/error.h"
#include "libavd/core/format.h"
#include "libavd/core/json.h"
#include "libavd/core/paths.h"

namespace avd::eval {
using nlohmann::json;
namespace {

std::string F(const json& v, int digits, double scale = 1.0) {
  return v.is_number() ? Fixed(v.get<double>() * scale, digits) : "–";
}

std::string FpsName(const json& g) { return g["method"] == "zed" ? "–" : F(g["fps"], 0); }

// Method ids (eval/runner.h): "fbdepth" or "mavnet:<model>" for who found the events, then
// "+depth:<model>" / "+depth-no-rgbf:<model>" when a depth regressor gave the ranges.
std::string MethodName(const std::string& method) {
  if (method == "zed") return "ZED stereo (S)";
  const size_t plus = method.find('+');
  const std::string events = method.substr(0, plus);
  std::string name = events == "fbdepth" ? "FBDepth (A+V)"
                     : events.rfind("mavnet:", 0) == 0
                         ? StrCat("MAVNet events (", events.substr(7), ")")
                         : events;
  if (plus == std::string::npos) return name;
  const std::string depth = method.substr(plus + 1);
  if (depth.rfind("depth:", 0) == 0)
    return StrCat(name, ", depth regressor (", depth.substr(6), ")");
  if (depth.rfind("depth-no-rgbf:", 0) == 0)
    return StrCat(name, ", depth regressor w/o RGB-F (", depth.substr(14), ")");
  return StrCat(name, " + ", depth);
}
std::string MethodName(const json& g) { return MethodName(g["method"].get<std::string>()); }

std::string Csv(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string o = "\"";
  for (char c : s) o += c == '"' ? std::string("\"\"") : std::string(1, c);
  return o + "\"";
}

}  // namespace

namespace {
// The title, the calibration and what the bins and the scores mean.
void Header(const json& r, const std::vector<std::string>& bins, std::ostringstream& s) {
  const auto edges = r["bins_m"].get<std::vector<double>>();
  s << "# FBDepth evaluation: " << r["dataset"].get<std::string>() << " ("
    << r["split"].get<std::string>() << ", " << r["sequences"] << " sequences)\n\n";
  if (r.contains("calibration") && r["calibration"].is_object()) {
    s << "Calibration: t_hw = " << F(r["calibration"]["t_hw_s"], 3, 1e3) << " ms";
    if (r["calibration"].contains("material_offsets_s") &&
        !r["calibration"]["material_offsets_s"].empty())
      s << " (with per-material offsets)";
    s << ".\n\n";
  }
  std::string bin_text;
  for (size_t k = 0; k < bins.size(); ++k) {
    bin_text += (k ? ", " : "") + bins[k] + " " +
                (k == 0                 ? StrCat("< ", edges[0], " m")
                 : k == bins.size() - 1 ? StrCat(">= ", edges.back(), " m")
                                        : StrCat(edges[k - 1], "-", edges[k], " m"));
  }
  s << "Distance bins: " << bin_text
    << ". Depth is the range from the camera to the sound source, scored over every "
       "matched event that is audible and visible (found or not); missed events are listed below "
       "and count against recall. An event is found when the "
       "prediction's mask overlaps the truth's (IoU > 0.5) and its time lies between the true "
       "frames around the contact at "
       "that fps, give or take a quarter of a frame interval (a frame whose exposure straddles the "
       "contact shows both sides of "
       "it; the strict counts are in the last column); recall = found / scored events (audible and "
       "inside the frames), precision = found / predicted (an event "
       "too faint to hear that is still found is not a false positive).\n\n";
}

// Paper Table III: method x fps (flow interpolation), AbsErr / AbsRel / RMSE per bin.
void DepthTable(const json& r, const std::vector<std::string>& bins, std::ostringstream& s) {
  s << "## Depth by distance (paper Table III)\n\n| Method | FPS | ";
  for (const char* m : {"AbsErr (m)", "AbsRel (%)", "RMSE (m)"}) {
    for (const std::string& b : bins) s << m << " " << b << " | ";
  }
  s << "AbsRel all (%) | n |\n|---|---|";
  for (size_t k = 0; k < 3 * bins.size() + 2; ++k) s << "---|";
  s << "\n";
  for (const json& g : r["groups"]) {
    if (g["method"] != "zed" && g["interp"] != "flow" && g["interp"] != "") continue;
    s << "| " << MethodName(g) << " | " << FpsName(g) << " | ";
    for (const char* key : {"abs_err_m", "abs_rel", "rmse_m"}) {
      for (const std::string& b : bins)
        s << F(g["depth"][b][key], std::string(key) == "abs_rel" ? 2 : 3,
               std::string(key) == "abs_rel" ? 100.0 : 1.0)
          << " | ";
    }
    s << F(g["depth"]["all"]["abs_rel"], 2, 100.0) << " | " << g["depth"]["all"]["n"] << " |\n";
  }
}

// Paper Table IV: the interpolation ablation at the highest fps, with event recall / precision.
void AblationTable(const json& r, double top, std::ostringstream& s) {
  s << "\n## Ablation at " << F(json(top), 0) << " fps (paper Table IV)\n\n"
    << "| Method | AbsErr (m) | AbsRel (%) | RMSE (m) | median err (m) | within 1% / 5% / 10% | "
       "Recall (%) | Precision (%) |\n"
    << "|---|---|---|---|---|---|---|---|\n";
  for (const char* interp : {"none", "center", "bbox", "centroid", "flow"}) {
    for (const json& g : r["groups"]) {
      if (g["method"] == "zed" || g["interp"] != interp || g["fps"].get<double>() != top) continue;
      const json& d = g["depth"]["all"];
      std::string base = MethodName(g);
      if (base.rfind("FBDepth (A+V)", 0) == 0) base = "FBDepth" + base.substr(13);
      const std::string name = std::string(interp) == "none"   ? base + " w/o interp"
                               : std::string(interp) == "flow" ? base + " (flow)"
                                                               : StrCat(base, " w/ ", interp);
      s << "| " << name << " | " << F(d["abs_err_m"], 3) << " | " << F(d["abs_rel"], 2, 100)
        << " | " << F(d["rmse_m"], 3) << " | " << F(d["median_abs_err_m"], 3) << " | "
        << F(d["within_1pct"], 0, 100) << " / " << F(d["within_5pct"], 0, 100) << " / "
        << F(d["within_10pct"], 0, 100) << " | " << F(g["events"]["recall"], 1, 100) << " | "
        << F(g["events"]["precision"], 1, 100) << " |\n";
    }
  }
}

// Paper Fig. 5: depth per material at the highest fps, flow.
void MaterialTable(const json& r, double top, std::ostringstream& s) {
  s << "\n## Depth per material at " << F(json(top), 0) << " fps, flow (paper Fig. 5)\n\n"
    << "| Method | Material | n | median AbsErr (m) | AbsErr (m) | AbsRel (%) | RMSE (m) "
       "|\n|---|---|---|---|---|---|---|\n";
  for (const json& g : r["groups"]) {
    if (g["method"] == "zed" || g["interp"] != "flow" || g["fps"].get<double>() != top) continue;
    for (const auto& [m, d] : g["materials"].items()) {
      s << "| " << MethodName(g) << " | " << m << " | " << d["n"] << " | "
        << F(d["median_abs_err_m"], 3) << " | " << F(d["abs_err_m"], 3) << " | "
        << F(d["abs_rel"], 2, 100) << " | " << F(d["rmse_m"], 3) << " |\n";
    }
  }
}

// Paper Fig. 4: timing errors per fps, where truth has exact times.
void TimingTable(const json& r, std::ostringstream& s) {
  s << "\n## Timing errors against exact truth (paper Fig. 4)\n\n"
    << "| Method | FPS | interp | n | video median abs (ms) | video p90 (ms) | video bias (ms) | "
       "audio median abs (ms) | audio p90 (ms) |\n"
    << "|---|---|---|---|---|---|---|---|---|\n";
  for (const json& g : r["groups"]) {
    if (g["method"] == "zed" || !g.contains("temporal")) continue;
    const json& v = g["temporal"]["video_ms"];
    const json& a = g["temporal"]["audio_ms"];
    // a depth model's rows have their events' times: the same as the events' own method's
    if (v["n"].get<int>() == 0 || g["method"].get<std::string>().find('+') != std::string::npos)
      continue;
    s << "| " << MethodName(g) << " | " << FpsName(g) << " | " << g["interp"].get<std::string>()
      << " | " << v["n"] << " | " << F(v["median_abs_ms"], 3) << " | " << F(v["p90_abs_ms"], 3)
      << " | " << F(v["median_ms"], 3) << " | " << F(a["median_abs_ms"], 3) << " | "
      << F(a["p90_abs_ms"], 3) << " |\n";
  }
}

// Event counts, recall and precision per fps and interp.
void EventsTable(const json& r, std::ostringstream& s) {
  s << "\n## Events\n\n| Method | FPS | interp | truth | audible | visible | scored | predicted | "
       "found | found scored | recall (%) | precision (%) | strict recall / precision (%) "
       "|\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const json& g : r["groups"]) {
    // a depth model's rows find the events their own method found
    if (g["method"] == "zed" || g["method"].get<std::string>().find('+') != std::string::npos)
      continue;
    const json& e = g["events"];
    s << "| " << MethodName(g) << " | " << FpsName(g) << " | " << g["interp"].get<std::string>()
      << " | " << e["truth"] << " | " << e["audible"] << " | " << e["visible"] << " | "
      << e["scorable"] << " | " << e["predicted"] << " | " << e["found"] << " | "
      << e["found_scorable"] << " | " << F(e["recall"], 1, 100) << " | "
      << F(e["precision"], 1, 100) << " | " << F(e["recall_strict"], 1, 100) << " / "
      << F(e["precision_strict"], 1, 100) << " |\n";
  }
}

// Where the calibration has an audio clock drift (issue 17): each run's depth with the drift term
// and without it, over the events whose prediction carries one.
void DriftTable(const json& r, std::ostringstream& s) {
  bool any = false;
  for (const json& g : r["groups"]) any |= g.contains("drift");
  if (!any) return;
  const json& cal = r.value("calibration", json(nullptr));
  s << "\n## Audio clock drift\n\n";
  if (cal.is_object()) {
    s << "The calibration's drift: " << F(cal.value("drift_ppm", json(0.0)), 2)
      << " ppm from t_ref " << F(cal.value("t_ref_s", json(0.0)), 1)
      << " s (per device where it has one). ";
  }
  s << "Without its term each range is off by drift (t - t_ref) (1/v - 1/c)^-1, growing along "
       "the recording.\n\n| Method | FPS | interp | n | AbsErr (m) | median abs err (m) | AbsErr "
       "without drift (m) | median abs err without (m) |\n|---|---|---|---|---|---|---|---|\n";
  for (const json& g : r["groups"]) {
    if (!g.contains("drift")) continue;
    const json& d = g["drift"];
    s << "| " << MethodName(g) << " | " << FpsName(g) << " | " << g["interp"].get<std::string>()
      << " | " << d["events"] << " | " << F(d["depth"]["abs_err_m"], 3) << " | "
      << F(d["depth"]["median_abs_err_m"], 3) << " | " << F(d["depth_no_drift"]["abs_err_m"], 3)
      << " | " << F(d["depth_no_drift"]["median_abs_err_m"], 3) << " |\n";
  }
}

// The events missed at the highest fps (flow), with the reason.
void MissedTable(const json& r, double top, std::ostringstream& s) {
  for (const json& g : r["groups"]) {
    if (g["method"] == "zed" || g["interp"] != "flow" || g["fps"].get<double>() != top ||
        g["missed"].empty())
      continue;
    if (g["method"].get<std::string>().find('+') != std::string::npos) continue;
    s << "\nMissed by " << MethodName(g) << " at " << F(json(top), 0)
      << " fps (flow): \n\n| sequence | event | range (m) | material | audible | visible | why "
         "|\n|---|---|---|---|---|---|---|\n";
    for (const json& m : g["missed"]) {
      s << "| " << m["sequence"].get<std::string>() << " | " << m["event"] << " | "
        << F(m["range_m"], 2) << " | " << m["material"].get<std::string>() << " | "
        << (m["audible"].get<bool>() ? "yes" : "no") << " | "
        << (m.value("visible", true) ? "yes" : "no") << " | " << m["reason"].get<std::string>()
        << " |\n";
    }
  }
}

}  // namespace

std::string ReportMarkdown(const json& r) {
  std::ostringstream s;
  const auto bins = r["bin_names"].get<std::vector<std::string>>();
  double top = 0;  // the highest fps of the run
  for (const json& g : r["groups"]) {
    if (g["method"] != "zed") top = std::max(top, g["fps"].get<double>());
  }
  Header(r, bins, s);
  DepthTable(r, bins, s);
  AblationTable(r, top, s);
  MaterialTable(r, top, s);
  TimingTable(r, s);
  EventsTable(r, s);
  DriftTable(r, s);
  MissedTable(r, top, s);
  for (const json& n : r["notes"]) s << "\nNote: " << n.get<std::string>() << "\n";
  return s.str();
}

const OutputKind& ReportOutputKind() {
  static const OutputKind k{"avd-eval", "report", "report.json", "avd-report", ""};
  return k;
}

void WriteReport(const std::filesystem::path& dir_in, const ScoreResult& res,
                 const std::vector<Prediction>* predictions,
                 const std::vector<nlohmann::json>* notes, const PageOptions* page) {
  const std::filesystem::path dir = NormalizeOutputPath(dir_in, "--report");
  CheckReplaceable(dir, ReportOutputKind(), "--report");
  avd::json::Validate(res.report, avd::json::Schema("report"), "report.json (generated)");
  std::string csv;
  for (const auto& row : res.csv) {
    for (size_t i = 0; i < row.size(); ++i) csv += (i ? "," : "") + Csv(row[i]);
    csv += "\n";
  }
  RemoveStaleStages(dir);
  const std::filesystem::path stage = StagingPath(dir);
  std::error_code ec;
  std::filesystem::remove_all(stage, ec);
  std::filesystem::create_directories(stage);
  try {
    if (predictions) WritePredictions(stage / "predictions.jsonl", *predictions);
    if (notes) {
      std::string lines;
      for (const nlohmann::json& n : *notes) lines += n.dump() + "\n";
      WriteFileAtomic(stage / "notes.jsonl", lines);
    }
    WriteFileAtomic(stage / "report.md", ReportMarkdown(res.report));
    WriteFileAtomic(stage / "events.csv", csv);
    if (page) WriteReportPage(stage, res, predictions, *page);
    WriteFileAtomic(stage / "report.json", res.report.dump(2) + "\n");  // the marker, last
    SwapDirectoryInto(stage, dir);
  } catch (...) {
    std::filesystem::remove_all(stage, ec);
    throw;
  }
}

}  // namespace avd::eval
