#include "libavd/eval/report_rows.h"

#include <cmath>
#include <cstdlib>
#include <limits>
#include <set>

namespace avd::eval {

EventRows::EventRows(const std::vector<std::vector<std::string>>& csv) : csv_(csv) {
  for (size_t i = 0; !csv_.empty() && i < csv_[0].size(); ++i) col_[csv_[0][i]] = i;
}

const std::string& EventRows::At(size_t r, const std::string& c) const {
  static const std::string kEmpty;
  const auto it = col_.find(c);
  return it == col_.end() || it->second >= csv_[r].size() ? kEmpty : csv_[r][it->second];
}

double EventRows::Num(size_t r, const std::string& c) const {
  const std::string& s = At(r, c);
  return s.empty() ? std::numeric_limits<double>::quiet_NaN() : std::strtod(s.c_str(), nullptr);
}

bool LeadRun::Is(const EventRows& rows, size_t r) const {
  return rows.At(r, "method") == method && rows.At(r, "interp") == interp &&
         std::abs(rows.Num(r, "fps") - top) < 1e-9;
}

LeadRun LeadRunOf(const nlohmann::json& report) {
  LeadRun l;
  for (const nlohmann::json& g : report["groups"]) {
    const std::string m = g.value("method", "");
    if (m != "zed" && (l.method.empty() || (m == "fbdepth" && l.method != "fbdepth"))) l.method = m;
  }
  std::set<double> fps;
  for (const nlohmann::json& g : report["groups"]) {
    if (g.value("method", "") == l.method) fps.insert(g.value("fps", 0.0));
  }
  l.fps.assign(fps.begin(), fps.end());
  l.top = l.fps.empty() ? 0 : l.fps.back();
  for (const nlohmann::json& g : report["groups"]) {
    if (g.value("method", "") != l.method || std::abs(g.value("fps", 0.0) - l.top) > 1e-9) continue;
    const std::string i = g.value("interp", "");
    if (l.interp.empty() || i == "flow") l.interp = i;
  }
  return l;
}

}  // namespace avd::eval
