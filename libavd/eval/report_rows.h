// What the report page (report_page.cc, report_html.cc) reads of a scored run: events.csv's rows
// by column name, and the lead run whose predictions a truth event's strip marks.
#pragma once

#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace avd::eval {

// events.csv (ScoreResult::csv: header first) by column name; a missing column reads empty.
class EventRows {
 public:
  explicit EventRows(const std::vector<std::vector<std::string>>& csv);
  size_t size() const { return csv_.size(); }  // header included: rows are 1..size()-1
  const std::string& At(size_t r, const std::string& column) const;
  double Num(size_t r, const std::string& column) const;  // NaN when empty
  const std::vector<std::string>& Header() const { return csv_[0]; }
  const std::vector<std::string>& Row(size_t r) const { return csv_[r]; }

 private:
  const std::vector<std::vector<std::string>>& csv_;
  std::map<std::string, size_t> col_;
};

// fbdepth (else the first method that is not the ZED baseline), its rates, and at the highest
// one flow where it was run (else its first interpolation).
struct LeadRun {
  std::string method, interp;
  std::vector<double> fps;                         // the method's rates, ascending
  double top = 0;                                  // the highest
  bool Is(const EventRows& rows, size_t r) const;  // the row is this run's at the top rate
};
LeadRun LeadRunOf(const nlohmann::json& report);

}  // namespace avd::eval
