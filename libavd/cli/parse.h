// Numbers on the command line. Pairs ("1280x720", "2:65", "1/4"): exactly two fields around one
// separator, each wholly a finite number of the asked kind ("12x", "1280xx720", "1e3x720" for
// whole numbers, " 3/4", "nan:3" are refused), else a usage error naming the flag and the form.
#pragma once

#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "libavd/cli/cli_fwd.h"
#include "libavd/core/options.h"

namespace avd::cli {

// The one rule for numeric options, in every tool: the whole text is a number ("12x", "" and
// " 3" are not), finite ("nan", "inf" and "1e400" are not) and inside [lo, hi]; otherwise a usage
// error (exit 2) naming the option, the value and the range. CLI11 applies it to each element of
// a list option ("--fps 30,60").
CLI::Validator RealIn(double lo, double hi);
CLI::Validator WholeIn(int64_t lo, int64_t hi);

// The flags an options table declares (options::Table::Flag): each added to `app` with the
// field's doc, default and range (checked as it is parsed: a usage error naming the flag), its
// text kept until Overrides() turns the flags the user gave into a config document, applied
// after the --config file so that a flag given wins over the file, the file over the default.
class TableFlags {
 public:
  void Add(CLI::App& app, const std::vector<options::FieldInfo>& fields,
           const nlohmann::json& defaults);
  nlohmann::json Overrides() const;

 private:
  CLI::App* app_ = nullptr;
  std::vector<options::FieldInfo> fields_;
  std::map<std::string, std::string> text_;  // by flag; map nodes stay put for CLI11
};

// A --config file: read and parsed, its problems usage errors (it stands for options).
nlohmann::json ReadConfigFile(const std::string& path);

std::pair<int64_t, int64_t> ParseWholePair(const std::string& text, char sep,
                                           const std::string& component, const std::string& flag,
                                           const std::string& form);
// --shard K/N: shard K of N, 1-based (1 <= K <= N <= 1e6); anything else is a usage error.
std::pair<int, int> ParseShard(const std::string& text, const std::string& component);
std::pair<double, double> ParseRealPair(const std::string& text, char sep,
                                        const std::string& component, const std::string& flag,
                                        const std::string& form);

}  // namespace avd::cli
