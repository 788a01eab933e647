// index.html of a report (eval/report_page.h): the tables of report.md as HTML, four inline SVG
// figures from events.csv and report.json, the events table and its strip viewer, and a small
// inline script (sorting, filtering, the viewer, and a self-check a browser test reads back).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <sstream>

#include "libavd/core/error.h"
#include "libavd/eval/report.h"
#include "libavd/eval/report_page.h"
#include "libavd/eval/report_rows.h"
#include "libavd/eval/score.h"
#include "libavd/eval/svg_plot.h"

namespace avd::eval {
using nlohmann::json;
namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
const char* const kFpsColors[] = {"#d62728", "#ff7f0e", "#2ca02c", "#1f77b4", "#9467bd"};

std::string Esc(const std::string& s) { return XmlEscape(s); }

// `code` and **bold** inside an escaped line.
std::string Inline(const std::string& raw) {
  const std::string s = Esc(raw);
  std::string o;
  bool code = false, bold = false;
  for (size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '`') {
      o += code ? "</code>" : "<code>";
      code = !code;
    } else if (!code && s.compare(i, 2, "**") == 0) {
      o += bold ? "</b>" : "<b>";
      bold = !bold;
      ++i;
    } else {
      o += s[i];
    }
  }
  if (code) o += "</code>";
  if (bold) o += "</b>";
  return o;
}

std::vector<std::string> Cells(const std::string& line) {
  std::vector<std::string> c;
  std::string cur;
  for (size_t i = 1; i < line.size(); ++i) {  // after the leading '|'
    if (line[i] == '|') {
      c.push_back(cur);
      cur.clear();
    } else {
      cur += line[i];
    }
  }
  for (std::string& x : c) {
    x.erase(0, x.find_first_not_of(' '));
    x.erase(x.find_last_not_of(' ') + 1);
  }
  return c;
}

// The subset of Markdown that ReportMarkdown writes: headings, tables, paragraphs.
std::string MarkdownToHtml(const std::string& md) {
  std::istringstream in(md);
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  std::string o;
  int heading = 0;
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::string& l = lines[i];
    if (l.empty()) continue;
    if (l[0] == '#') {
      const size_t n = l.find_first_not_of('#');
      const std::string level = std::to_string(std::min<size_t>(n + 1, 6));
      o += StrCat("<h", level, " id=\"t", ++heading, "\">", Inline(l.substr(n + 1)), "</h", level,
                  ">\n");
    } else if (l[0] == '|') {
      o += "<table class=\"md\"><thead><tr>";
      for (const std::string& c : Cells(l)) o += "<th>" + Inline(c) + "</th>";
      o += "</tr></thead><tbody>\n";
      if (i + 1 < lines.size() && lines[i + 1].rfind("|-", 0) == 0) ++i;
      while (i + 1 < lines.size() && !lines[i + 1].empty() && lines[i + 1][0] == '|') {
        o += "<tr>";
        for (const std::string& c : Cells(lines[++i])) o += "<td>" + Inline(c) + "</td>";
        o += "</tr>\n";
      }
      o += "</tbody></table>\n";
    } else {
      std::string p = Inline(l);
      while (i + 1 < lines.size() && !lines[i + 1].empty() && lines[i + 1][0] != '#' &&
             lines[i + 1][0] != '|')
        p += " " + Inline(lines[++i]);
      o += "<p>" + p + "</p>\n";
    }
  }
  return o;
}

// A row the depth tables score: matched, audible and visible (report.md's rule).
bool Scored(const EventRows& csv, size_t r) {
  return std::isfinite(csv.Num(r, "abs_err_m")) && csv.At(r, "audible") == "1" &&
         csv.At(r, "visible") == "1";
}

std::string FpsColor(const LeadRun& runs, double fps) {
  const auto it = std::find(runs.fps.begin(), runs.fps.end(), fps);
  const size_t i = it == runs.fps.end() ? 4 : static_cast<size_t>(it - runs.fps.begin());
  return kFpsColors[std::min<size_t>(4, i + (4 - std::min<size_t>(4, runs.fps.size())))];
}

// Paper Table III (§VI-A): AbsErr (m) close / mid / far.
struct PaperRow {
  const char* name;
  double fps;
  double abs_err[3];
};
constexpr PaperRow kTable3[] = {
    {"NeWCRFs (V)", 0, {0.553, 1.09, 3.27}},   {"ZED SDK (S)", 0, {0.083, 0.96, 5.10}},
    {"LEAStereo (S)", 0, {0.067, 0.66, 2.47}}, {"FBDepth", 30, {0.485, 0.83, 1.33}},
    {"FBDepth", 60, {0.418, 0.70, 1.11}},      {"FBDepth", 120, {0.392, 0.61, 0.98}},
    {"FBDepth", 240, {0.337, 0.58, 0.95}}};

std::string ErrorVsRange(const json& report, const EventRows& csv, const LeadRun& runs) {
  const auto bins = report["bin_names"].get<std::vector<std::string>>();
  const auto edges = report["bins_m"].get<std::vector<double>>();
  std::map<std::string, std::vector<double>> bin_ranges;
  double xmax = 1, ymax = 5.5;
  std::vector<double> errs;
  for (size_t r = 1; r < csv.size(); ++r) {
    if (Scored(csv, r)) {
      errs.push_back(csv.Num(r, "abs_err_m"));
      bin_ranges[csv.At(r, "bin")].push_back(csv.Num(r, "range_true_m"));
      xmax = std::max(xmax, csv.Num(r, "range_true_m"));
    }
  }
  ymax = std::max(ymax, 1.15 * Quantile(errs, 0.95));
  if (!std::isfinite(ymax)) ymax = 5.5;
  // Each bin's x: the median true range of its events here, else the middle of its edges.
  std::vector<double> bin_x;
  for (size_t b = 0; b < bins.size(); ++b) {
    const double lo = b == 0 ? 0 : edges[b - 1], hi = b < edges.size() ? edges[b] : lo * 1.5;
    const double med = Quantile(bin_ranges[bins[b]], 0.5);
    bin_x.push_back(std::isfinite(med) ? med : (lo + hi) / 2);
  }
  SvgPlot p(760, 360, "Depth error against range", "true range (m)", "|error| (m)");
  p.SetX(0, xmax * 1.05);
  p.SetY(0, ymax);
  for (size_t r = 1; r < csv.size(); ++r) {
    const double e = csv.Num(r, "abs_err_m");
    if (!Scored(csv, r)) continue;
    const std::string m = csv.At(r, "method");
    const bool lead = m == runs.method;
    if (lead && csv.At(r, "interp") != runs.interp) continue;
    const std::string color = lead         ? FpsColor(runs, csv.Num(r, "fps"))
                              : m == "zed" ? "#7f7f7f"
                                           : "#8c564b";
    p.Point(csv.Num(r, "range_true_m"), e, color, lead ? 'o' : 's', 2.2, false,
            csv.At(r, "sequence") + " #" + csv.At(r, "event") + " " + csv.At(r, "fps") + " fps");
  }
  for (const double fps : runs.fps) {
    const json* g = nullptr;
    for (const json& x : report["groups"]) {
      if (x.value("method", "") == runs.method && x.value("interp", "") == runs.interp &&
          x.value("fps", 0.0) == fps)
        g = &x;
    }
    if (!g) continue;
    std::vector<double> ys;
    for (const std::string& b : bins) {
      const json& d = (*g)["depth"][b];
      ys.push_back(d.value("n", 0) > 0 && d["abs_err_m"].is_number() ? d["abs_err_m"].get<double>()
                                                                     : kNaN);
    }
    p.Line(bin_x, ys, FpsColor(runs, fps));
    p.Legend(StrCat(runs.method, " ", fps, " fps (per bin)"), FpsColor(runs, fps), 'o', false,
             true);
  }
  for (const PaperRow& row : kTable3) {
    const bool fb = row.fps > 0;
    if (fb && std::find(runs.fps.begin(), runs.fps.end(), row.fps) == runs.fps.end()) continue;
    const std::string color = fb ? FpsColor(runs, row.fps) : "#555";
    const char shape = fb ? 'd' : row.name[0] == 'N' ? '^' : row.name[0] == 'Z' ? 's' : 'o';
    std::vector<double> ys(row.abs_err, row.abs_err + 3);
    for (size_t b = 0; b < 3 && b < bin_x.size(); ++b)
      p.Point(bin_x[b], ys[b], color, shape, 4.5, true, StrCat("paper: ", row.name, " ", bins[b]));
    if (fb) {
      p.Line(bin_x, ys, color, true, 1);
    }
    p.Legend(fb ? StrCat("paper FBDepth ", row.fps, " fps") : StrCat("paper ", row.name), color,
             shape, true);
  }
  return p.Svg("fig-error-range");
}

std::string MaterialBoxes(const EventRows& csv, const LeadRun& runs) {
  std::map<std::string, std::vector<double>> by;
  for (size_t r = 1; r < csv.size(); ++r) {
    if (csv.At(r, "method") != runs.method || csv.At(r, "interp") != runs.interp ||
        csv.Num(r, "fps") != runs.top || !Scored(csv, r))
      continue;
    by[csv.At(r, "material")].push_back(csv.Num(r, "abs_err_m"));
  }
  std::vector<std::string> names;
  std::vector<double> all;
  for (const auto& [m, v] : by) {
    names.push_back(m);
    all.insert(all.end(), v.begin(), v.end());
  }
  SvgPlot p(760, 300,
            StrCat("Depth error per material, ", runs.top, " fps ", runs.interp, " (Fig. 5)"),
            "material", "|error| (m)");
  p.SetCategories(names);
  const double top = Quantile(all, 0.95);
  p.SetY(0, std::isfinite(top) && top > 0 ? top * 1.2 : 1);
  for (size_t i = 0; i < names.size(); ++i) p.Box(static_cast<double>(i), by[names[i]], "#1f77b4");
  p.Legend("box: quartiles, median", "#1f77b4", 's');
  p.Legend("whiskers: p5 - p95", "#1f77b4", 'o', false, true);
  return p.Svg("fig-materials");
}

std::string TemporalCdfs(const EventRows& csv, const LeadRun& runs) {
  std::map<double, std::vector<double>> video;
  std::vector<double> audio;
  for (size_t r = 1; r < csv.size(); ++r) {
    if (csv.At(r, "method") != runs.method || csv.At(r, "interp") != runs.interp) continue;
    const double v = std::abs(csv.Num(r, "video_err_ms")), a = std::abs(csv.Num(r, "audio_err_ms"));
    if (std::isfinite(v)) video[csv.Num(r, "fps")].push_back(std::max(v, 1e-4));
    if (std::isfinite(a) && csv.Num(r, "fps") == runs.top) audio.push_back(std::max(a, 1e-4));
  }
  double lo = 1e9, hi = 1e-9;
  for (auto& [f, v] : video) {
    for (double x : v) lo = std::min(lo, x), hi = std::max(hi, x);
  }
  for (double x : audio) lo = std::min(lo, x), hi = std::max(hi, x);
  SvgPlot p(760, 320, StrCat("Temporal errors against exact truth, ", runs.interp, " (Fig. 4)"),
            "|error| (ms, log)", "share of events");
  p.SetX(std::pow(10.0, std::floor(std::log10(std::max(lo, 1e-4)))),
         std::pow(10.0, std::ceil(std::log10(std::max(hi, 1e-3)))), true);
  p.SetY(0, 1);
  auto cdf = [&](std::vector<double> v, const std::string& color, bool dashed,
                 const std::string& l) {
    std::sort(v.begin(), v.end());
    std::vector<double> x, y;
    for (size_t i = 0; i < v.size(); ++i) {
      x.push_back(v[i]);
      y.push_back(static_cast<double>(i + 1) / static_cast<double>(v.size()));
    }
    p.Line(x, y, color, dashed, 2);
    p.Legend(StrCat(l, " (n=", v.size(), ")"), color, 'o', false, true, dashed);
  };
  for (const auto& [f, v] : video) cdf(v, FpsColor(runs, f), false, StrCat("T_video ", f, " fps"));
  if (!audio.empty()) cdf(audio, "#000", true, StrCat("T_audio ", runs.top, " fps"));
  return p.Svg("fig-temporal");
}

std::string RecallPrecision(const json& report, const LeadRun& runs) {
  std::vector<std::pair<std::string, const json*>> gs;
  for (const json& g : report["groups"]) {
    if (g.value("method", "") != "zed" && g.value("fps", 0.0) == runs.top)
      gs.emplace_back(StrCat(g.value("method", ""), " ", g.value("interp", "")), &g);
  }
  std::vector<std::string> names;
  names.reserve(gs.size());
  for (const auto& [n, g] : gs) names.push_back(n);
  SvgPlot p(760, 300, StrCat("Recall and precision at ", runs.top, " fps (Table IV)"), "run", "%");
  p.SetCategories(names);
  p.SetY(0, 105);
  for (size_t i = 0; i < gs.size(); ++i) {
    const json& e = (*gs[i].second)["events"];
    p.Bar(static_cast<double>(i) - 0.17, 0.32, 100 * e.value("recall", 0.0), "#1f77b4");
    p.Bar(static_cast<double>(i) + 0.17, 0.32, 100 * e.value("precision", 0.0), "#ff7f0e");
  }
  p.HLine(94.5, "#1f77b4", "paper recall 94.5");
  p.HLine(98.7, "#ff7f0e", "paper precision");
  p.Legend("recall", "#1f77b4", 's');
  p.Legend("precision", "#ff7f0e", 's');
  return p.Svg("fig-recall");
}

// Range error along the recording, with and without the audio clock's drift term (issue 17):
// the lead run at the highest fps, each matched scored event at its true contact time. Empty
// when no prediction carries a drift term.
std::string DriftFigure(const EventRows& csv, const LeadRun& runs) {
  std::vector<double> t, with, without;
  for (size_t r = 1; r < csv.size(); ++r) {
    if (csv.At(r, "method") != runs.method || csv.At(r, "interp") != runs.interp ||
        csv.Num(r, "fps") != runs.top || !Scored(csv, r))
      continue;
    const double drift = csv.Num(r, "drift_s"), tv = csv.Num(r, "t_video_true_s");
    const double truth = csv.Num(r, "range_true_m");
    if (!std::isfinite(drift) || drift == 0 || !std::isfinite(tv)) continue;
    t.push_back(tv);
    with.push_back(csv.Num(r, "range_pred_m") - truth);
    without.push_back(csv.Num(r, "range_no_drift_m") - truth);
  }
  if (t.empty()) return "";
  double lo = 0, hi = 0;
  for (const std::vector<double>* v : {&with, &without}) {
    lo = std::min(lo, Quantile(*v, 0.02));
    hi = std::max(hi, Quantile(*v, 0.98));
  }
  const double pad = 0.1 * std::max(0.5, hi - lo);
  SvgPlot p(760, 320,
            StrCat("Range error along the recording, ", runs.top, " fps ", runs.interp,
                   " (audio clock drift)"),
            "time in the recording (s)", "range error (m)");
  p.SetX(0, std::max(1.0, *std::max_element(t.begin(), t.end()) * 1.03));
  p.SetY(lo - pad, hi + pad);
  p.HLine(0, "#999", "");
  for (size_t i = 0; i < t.size(); ++i) {
    p.Point(t[i], without[i], "#d62728", 's', 2.2, true);
    p.Point(t[i], with[i], "#1f77b4", 'o', 2.2);
  }
  p.Legend(StrCat("as run, n=", t.size()), "#1f77b4", 'o');
  p.Legend("no drift term", "#d62728", 's', true);
  return p.Svg("fig-drift");
}

const char* kStyle =
    R"(body{font:14px/1.4 sans-serif;margin:0 24px 40px;color:#222;max-width:1400px}
header{position:sticky;top:0;background:#fff;border-bottom:1px solid #ccc;padding:8px 0;z-index:2}
nav a{margin-right:14px}h1{font-size:20px;margin:6px 0}h2{font-size:17px;margin-top:28px}
table{border-collapse:collapse;margin:8px 0;font-size:12px}td,th{border:1px solid #ddd;padding:2px 6px;text-align:right}
th{background:#f2f2f2}td:first-child,th:first-child{text-align:left}figure{margin:12px 0}
figcaption{font-size:12px;color:#555;max-width:760px}#events-table tbody tr{cursor:pointer}
#events-table tbody tr:hover{background:#eef5ff}#events-table tr.sel{background:#d8e8ff}
#events-table th{cursor:pointer;position:sticky;top:0}#viewer{position:sticky;top:48px;background:#fff;padding:6px 0;z-index:1;min-height:40px}
#viewer img{max-width:100%;border:1px solid #ccc}.scroll{max-height:560px;overflow:auto}
code{background:#f4f4f4;padding:0 3px})";

const char* kScript = R"JS(
(function () {
  'use strict';
  var table = document.getElementById('events-table');
  var body = table.tBodies[0];
  var viewer = document.getElementById('strip');
  var caption = document.getElementById('strip-caption');
  var filter = document.getElementById('group-filter');
  function show(tr) {
    var prev = body.querySelector('tr.sel');
    if (prev) prev.classList.remove('sel');
    tr.classList.add('sel');
    var src = tr.getAttribute('data-strip');
    if (src) { viewer.src = src; viewer.alt = 'strip ' + src; viewer.style.display = ''; }
    caption.textContent = tr.getAttribute('data-caption') || '';
  }
  body.addEventListener('click', function (ev) {
    var tr = ev.target.closest('tr');
    if (tr) show(tr);
  });
  function applyFilter() {
    var g = filter.value;
    Array.prototype.forEach.call(body.rows, function (tr) {
      tr.style.display = (g === '' || tr.getAttribute('data-group') === g) ? '' : 'none';
    });
  }
  filter.addEventListener('change', applyFilter);
  applyFilter();
  var dir = {};
  Array.prototype.forEach.call(table.tHead.rows[0].cells, function (th, col) {
    th.addEventListener('click', function () {
      dir[col] = -(dir[col] || -1);
      var rows = Array.prototype.slice.call(body.rows);
      rows.sort(function (a, b) {
        var x = a.cells[col].textContent, y = b.cells[col].textContent;
        var nx = parseFloat(x), ny = parseFloat(y);
        var c = (isNaN(nx) || isNaN(ny)) ? x.localeCompare(y) : nx - ny;
        if (isNaN(nx) !== isNaN(ny)) c = isNaN(nx) ? 1 : -1;
        return c * dir[col];
      });
      rows.forEach(function (tr) { body.appendChild(tr); });
    });
  });
  // The self-check a browser test reads back from the DOM: sections, figures, and every strip
  // the table refers to, loaded.
  var check = document.getElementById('selfcheck');
  var sections = document.querySelectorAll('section[data-section]');
  check.setAttribute('data-sections', Array.prototype.map.call(sections, function (s) {
    return s.getAttribute('data-section'); }).join(','));
  check.setAttribute('data-figures', String(document.querySelectorAll('figure svg.plot').length));
  var srcs = {};
  Array.prototype.forEach.call(body.rows, function (tr) {
    var s = tr.getAttribute('data-strip');
    if (s) srcs[s] = true;
  });
  var list = Object.keys(srcs), loaded = 0, failed = 0;
  check.setAttribute('data-strips-total', String(list.length));
  function done() {
    check.setAttribute('data-strips-loaded', String(loaded));
    check.setAttribute('data-strips-failed', String(failed));
    if (loaded + failed === list.length) check.setAttribute('data-ready', '1');
  }
  if (location.search.indexOf('check') >= 0) {
    list.forEach(function (s) {
      var img = new Image();
      img.onload = function () { if (img.naturalWidth > 0) loaded++; else failed++; done(); };
      img.onerror = function () { failed++; done(); };
      img.src = s;
    });
  }
  done();
  var first = body.querySelector('tr[data-strip]:not([style*="none"])');
  if (first) show(first);
})();
)JS";

std::string EventsSection(const EventRows& csv, const std::vector<std::string>& names, bool strips,
                          const LeadRun& runs) {
  static const char* kCols[] = {"method",       "fps",          "interp",       "sequence",
                                "event",        "material",     "bin",          "matched",
                                "found",        "iou",          "video_err_ms", "audio_err_ms",
                                "range_true_m", "range_pred_m", "abs_err_m"};
  std::set<std::string> groups;
  std::string rows;
  for (size_t r = 1; r < csv.size(); ++r) {
    const std::string g =
        csv.At(r, "method") + " " + csv.At(r, "fps") + " fps " + csv.At(r, "interp");
    groups.insert(g);
    std::string cap =
        g + " · " + csv.At(r, "sequence") + " " +
        (csv.At(r, "event").empty() ? "unmatched prediction" : "event " + csv.At(r, "event"));
    rows += "<tr data-group=\"" + Esc(g) + "\"" +
            (strips ? " data-strip=\"events/" + Esc(names[r]) + ".png\"" : "") +
            " data-caption=\"" + Esc(cap) + "\">";
    for (const char* c : kCols) {
      std::string v = csv.At(r, c);
      const double d = csv.Num(r, c);
      if (std::isfinite(d) && v.find('.') != std::string::npos && std::string(c) != "fps") {
        char b[32];
        std::snprintf(b, sizeof(b), "%.3f", d);
        v = b;
      }
      rows += "<td>" + Esc(v) + "</td>";
    }
    rows += "</tr>\n";
  }
  const std::string lead = StrCat(runs.method, " ", runs.top, " fps ", runs.interp);
  std::string o =
      "<section id=\"events\" data-section=\"events\"><h2>Events</h2>\n"
      "<p>Every row of <code>events.csv</code>; click a row for its strip (frames "
      "around the contact with the mask and the fitted paths, the audio with its "
      "envelope, and the time marks), a header to sort.</p>\n"
      "<div id=\"viewer\"><img id=\"strip\" alt=\"\" style=\"display:none\">"
      "<div id=\"strip-caption\"></div></div>\n<label>Run <select id=\"group-filter\">"
      "<option value=\"\">all</option>";
  for (const std::string& g : groups)
    o += "<option" + std::string(g == lead ? " selected" : "") + ">" + Esc(g) + "</option>";
  o += "</select></label>\n<div class=\"scroll\"><table id=\"events-table\"><thead><tr>";
  for (const char* c : kCols) o += std::string("<th>") + c + "</th>";
  return o + "</tr></thead><tbody>\n" + rows + "</tbody></table></div></section>\n";
}
}  // namespace

std::string ReportHtml(const json& report, const std::vector<std::vector<std::string>>& csv_rows,
                       const std::vector<std::string>& strip_names, bool strips) {
  const EventRows csv(csv_rows);
  const LeadRun runs = LeadRunOf(report);
  std::string title = StrCat("FBDepth evaluation: ", report.value("dataset", ""), " (",
                             report.value("split", ""), ")");
  std::string o =
      "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
      "<meta name=\"viewport\" content=\"width=device-width\"><title>" +
      Esc(title) + "</title><style>" + kStyle + "</style></head><body>\n";
  o += "<header><h1>" + Esc(title) +
       "</h1><nav><a href=\"#tables\">Tables</a><a "
       "href=\"#figures\">Figures</a><a href=\"#events\">Events</a></nav></header>\n";
  o += "<section id=\"tables\" data-section=\"tables\">\n" +
       MarkdownToHtml(ReportMarkdown(report)) + "</section>\n";
  o += "<section id=\"figures\" data-section=\"figures\"><h2>Figures</h2>\n";
  const std::pair<std::string, std::string> figs[] = {
      {ErrorVsRange(report, csv, runs),
       "Each matched event's |error| against its true range (the lead method at each fps, "
       "its interpolation; other methods as squares); lines: this run's AbsErr per distance bin; "
       "hollow markers and dashed lines: the paper's Table III at each bin."},
      {MaterialBoxes(csv, runs), "|error| per material (paper Fig. 5)."},
      {TemporalCdfs(csv, runs),
       "CDFs of |T̂_video − T_video| per fps and of |T̂_audio − T_audio| at the highest fps, over "
       "matched events with exact truth (paper Fig. 4)."},
      {RecallPrecision(report, runs),
       "Event recall and precision per method and interpolation at the highest fps; dashed: the "
       "paper's FBDepth (Table IV)."}};
  for (const auto& [svg, cap] : figs)
    o += "<figure>" + svg + "<figcaption>" + Esc(cap) + "</figcaption></figure>\n";
  if (const std::string drift = DriftFigure(csv, runs); !drift.empty()) {
    o += "<figure>" + drift + "<figcaption>" +
         Esc("Each matched event's range error (predicted − true) against its contact's time in "
             "the recording: as run (the audio clock's drift corrected) and without the drift "
             "term, which grows along the recording.") +
         "</figcaption></figure>\n";
  }
  o += "</section>\n" + EventsSection(csv, strip_names, strips, runs);
  o += "<div id=\"selfcheck\" hidden></div>\n<script>" + std::string(kScript) +
       "</script>\n</body></html>\n";
  return o;
}

}  // namespace avd::eval
