#include "libavd/eval/clip_calibration.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "libavd/core/error.h"
#include "libavd/core/json.h"
#include "libavd/core/stats.h"
#include "libavd/pipeline/depth.h"

namespace avd::eval {
using nlohmann::json;

namespace {
constexpr const char* kComponent = "eval.clip_calibration";

double NumberAt(const json& j, const char* key, const std::string& where) {
  if (!j.is_object() || !j.contains(key) || !j[key].is_number())
    throw Error(kComponent, StrCat(where, "/", key, ": a number is required"));
  return j[key].get<double>();
}
}  // namespace

void ClipCalibrateOptions::Check() const {
  const bool ok = match_s > 0 && min_span_s >= 0 && spot_radius_px > 0 && min_spot_events >= 2 &&
                  min_pair_s >= 0 && std::isfinite(t_hw_s) && temperature_c > -60 &&
                  temperature_c < 70;
  if (!ok) {
    throw Error(kComponent,
                "match_s and spot_radius_px must be > 0, min_spot_events >= 2, spans >= 0, the "
                "temperature in (-60, 70) C",
                ErrorKind::kUsage);
  }
}

std::vector<ClipEvent> ReadClipEvents(const std::string& path, double* temperature_c) {
  const json doc = avd::json::ParseFile(path);
  if (!doc.is_object() || !doc.contains("events") || !doc["events"].is_array())
    throw Error(kComponent, StrCat(path, ": /events: not `avd-eval clip --json` output"));
  if (temperature_c != nullptr && doc.contains("temperature_c") && doc["temperature_c"].is_number())
    *temperature_c = doc["temperature_c"].get<double>();
  std::vector<ClipEvent> out;
  for (size_t i = 0; i < doc["events"].size(); ++i) {
    const json& e = doc["events"][i];
    const std::string where = StrCat(path, ": /events/", i);
    ClipEvent c;
    c.t_video_s = NumberAt(e, "t_video_s", where);
    c.t_audio_s = NumberAt(e, "t_audio_s", where);
    c.range_m = NumberAt(e, "range_m", where);
    if (!e.contains("bbox") || !e["bbox"].is_array() || e["bbox"].size() != 4)
      throw Error(kComponent, StrCat(where, "/bbox: [x, y, width, height] is required"));
    const std::vector<double> b = e["bbox"].get<std::vector<double>>();
    c.x_px = b[0] + 0.5 * b[2];
    c.y_px = b[1] + 0.5 * b[3];
    c.size_px = std::max(b[2], b[3]);
    out.push_back(c);
  }
  return out;
}

std::vector<KnownEvent> ReadKnownEvents(const std::string& path) {
  const json doc = avd::json::ParseFile(path);
  const json& rows = doc.is_array()                              ? doc
                     : doc.is_object() && doc.contains("events") ? doc["events"]
                                                                 : json();
  if (!rows.is_array())
    throw Error(kComponent,
                StrCat(path, ": /events: an array of {t_video_s, range_m} is required"));
  std::vector<KnownEvent> out;
  for (size_t i = 0; i < rows.size(); ++i) {
    const std::string where = StrCat(path, ": ", doc.is_array() ? "" : "/events", "/", i);
    KnownEvent k{NumberAt(rows[i], "t_video_s", where), NumberAt(rows[i], "range_m", where)};
    if (!(k.range_m > 0)) throw Error(kComponent, StrCat(where, "/range_m: must be > 0"));
    out.push_back(k);
  }
  return out;
}

CalibrationResult CalibrateFromKnown(const std::vector<ClipEvent>& events,
                                     const std::vector<KnownEvent>& known,
                                     const ClipCalibrateOptions& o) {
  o.Check();
  std::vector<double> t, y;
  std::vector<bool> taken(events.size(), false);
  for (const KnownEvent& k : known) {
    size_t best = events.size();
    for (size_t i = 0; i < events.size(); ++i) {
      const double d = std::abs(events[i].t_video_s - k.t_video_s);
      if (!taken[i] && d <= o.match_s &&
          (best == events.size() || d < std::abs(events[best].t_video_s - k.t_video_s)))
        best = i;
    }
    if (best == events.size()) continue;
    taken[best] = true;
    const ClipEvent& e = events[best];
    t.push_back(e.t_video_s);
    y.push_back(pipeline::OffsetFor(e.t_video_s, e.t_audio_s, k.range_m, o.temperature_c));
  }
  if (t.empty()) {
    throw Error(kComponent,
                StrCat("none of the ", known.size(), " known events has a clip event within ",
                       o.match_s, " s of its t_video_s"));
  }
  CalibrationResult r;
  r.events = static_cast<int>(t.size());
  json fit;
  const double slope = FitDriftLine(t, y, o.min_span_s, &fit);
  const double b = std::isfinite(slope) ? slope : 0.0;
  // t_hw where the known events are (their median time): the line's level is best known there,
  // not at the recording's start, where the slope's error would be extrapolated into it.
  const double t_ref = Median(t);
  std::vector<double> level;
  for (size_t i = 0; i < t.size(); ++i) level.push_back(y[i] - b * (t[i] - t_ref));
  r.calibration.calibrated = true;
  r.calibration.t_hw_s = Median(level);
  r.calibration.drift_ppm = b * 1e6;
  r.calibration.t_ref_s = t_ref;
  std::vector<double> dev;
  dev.reserve(level.size());
  for (double v : level) dev.push_back(std::abs(v - r.calibration.t_hw_s));
  r.spread_s = Median(dev);
  fit["matched"] = t.size();
  fit["known"] = known.size();
  fit["mode"] = "known";
  r.drift = fit;
  return r;
}

namespace {
struct Spot {
  double x = 0, y = 0, size = 0;
  std::vector<size_t> members;
};

// Events at one place in the frame, in time order: each joins the first spot whose centre (the
// mean of its members') lies within the radius and whose size is within a factor 1.5.
std::vector<Spot> GroupBySpot(const std::vector<ClipEvent>& events, double radius_px) {
  std::vector<Spot> spots;
  for (size_t i = 0; i < events.size(); ++i) {
    const ClipEvent& e = events[i];
    auto it = std::find_if(spots.begin(), spots.end(), [&](const Spot& s) {
      const double ratio = std::max(e.size_px, 1.0) / std::max(s.size, 1.0);
      return std::hypot(e.x_px - s.x, e.y_px - s.y) <= radius_px && ratio < 1.5 && ratio > 1 / 1.5;
    });
    if (it == spots.end()) {
      spots.push_back({e.x_px, e.y_px, e.size_px, {i}});
      continue;
    }
    const auto n = static_cast<double>(it->members.size());
    it->x = (it->x * n + e.x_px) / (n + 1);
    it->y = (it->y * n + e.y_px) / (n + 1);
    it->size = (it->size * n + e.size_px) / (n + 1);
    it->members.push_back(i);
  }
  return spots;
}

// The pooled within-spot slope: the median of the slopes of every pair in one spot at least
// min_pair_s apart (NaN: none).
double PooledSlope(const std::vector<ClipEvent>& ev, const std::vector<Spot>& spots,
                   const std::vector<std::vector<bool>>& keep, double min_pair_s, int* pairs) {
  std::vector<double> slopes;
  for (size_t g = 0; g < spots.size(); ++g) {
    const std::vector<size_t>& m = spots[g].members;
    for (size_t a = 0; a < m.size(); ++a) {
      for (size_t b = a + 1; b < m.size(); ++b) {
        if (!keep[g][a] || !keep[g][b]) continue;
        const ClipEvent& p = ev[m[a]];
        const ClipEvent& q = ev[m[b]];
        const double dt = q.t_video_s - p.t_video_s;
        if (std::abs(dt) < std::max(min_pair_s, 1e-6)) continue;
        slopes.push_back(((q.t_audio_s - q.t_video_s) - (p.t_audio_s - p.t_video_s)) / dt);
      }
    }
  }
  *pairs = static_cast<int>(slopes.size());
  return slopes.empty() ? std::numeric_limits<double>::quiet_NaN() : Median(slopes);
}
}  // namespace

CalibrationResult SelfCalibrateDrift(const std::vector<ClipEvent>& ev,
                                     const ClipCalibrateOptions& o) {
  o.Check();
  std::vector<Spot> spots = GroupBySpot(ev, o.spot_radius_px);
  std::erase_if(
      spots, [&](const Spot& s) { return static_cast<int>(s.members.size()) < o.min_spot_events; });
  std::vector<std::vector<bool>> keep;
  keep.reserve(spots.size());
  for (const Spot& s : spots) keep.emplace_back(s.members.size(), true);
  int pairs = 0;
  double slope = PooledSlope(ev, spots, keep, o.min_pair_s, &pairs);
  CalibrationResult r;
  r.calibration.calibrated = true;
  r.calibration.t_hw_s = o.t_hw_s;
  json fit = {{"mode", "self"}, {"spots", spots.size()}};
  if (!std::isfinite(slope)) {
    fit["fitted"] = false;
    fit["reason"] = StrCat("no spot holds ", o.min_spot_events, " events at least ", o.min_pair_s,
                           " s apart (", ev.size(), " events, radius ", o.spot_radius_px, " px)");
    r.drift = fit;
    return r;
  }
  // Off their spot's level by over 10 ms: a mismatched sound; the slope pooled again without,
  // twice (the inliers of the first refit decide the second).
  for (int pass = 0; pass < 2; ++pass) {
    for (size_t g = 0; g < spots.size(); ++g) {
      std::vector<double> level;
      for (size_t i : spots[g].members)
        level.push_back((ev[i].t_audio_s - ev[i].t_video_s) - slope * ev[i].t_video_s);
      const double mid = Median(level);
      for (size_t k = 0; k < level.size(); ++k) keep[g][k] = std::abs(level[k] - mid) <= 0.010;
    }
    slope = PooledSlope(ev, spots, keep, o.min_pair_s, &pairs);
  }
  // The slope's standard error from the kept events' scatter about their spot's mean level,
  // a degree of freedom for each spot that kept any and one for the slope.
  int outliers = 0, events = 0, used_spots = 0;
  double rr = 0, ss = 0;
  for (size_t g = 0; g < spots.size(); ++g) {
    double lm = 0, tm = 0;
    int n = 0;
    for (size_t k = 0; k < spots[g].members.size(); ++k) {
      const ClipEvent& e = ev[spots[g].members[k]];
      if (!keep[g][k]) continue;
      lm += (e.t_audio_s - e.t_video_s) - slope * e.t_video_s;
      tm += e.t_video_s;
      ++n;
    }
    outliers += static_cast<int>(spots[g].members.size()) - n;
    if (n == 0) continue;
    ++used_spots;
    events += n;
    lm /= n;
    tm /= n;
    for (size_t k = 0; k < spots[g].members.size(); ++k) {
      const ClipEvent& e = ev[spots[g].members[k]];
      if (!keep[g][k]) continue;
      const double res = (e.t_audio_s - e.t_video_s) - slope * e.t_video_s - lm;
      rr += res * res;
      ss += (e.t_video_s - tm) * (e.t_video_s - tm);
    }
  }
  const auto dof = static_cast<double>(events) - static_cast<double>(used_spots) - 1;
  const double se = dof > 0 && ss > 0 ? std::sqrt(rr / dof / ss) : 0;
  r.calibration.drift_ppm = slope * 1e6;
  r.calibration.t_ref_s = 0;
  r.events = events;
  fit.update({{"fitted", true},
              {"events", events},
              {"pairs", pairs},
              {"outliers", outliers},
              {"drift_ppm", slope * 1e6},
              {"stderr_ppm", se * 1e6}});
  r.drift = fit;
  return r;
}

}  // namespace avd::eval
