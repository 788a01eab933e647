#include "libavd/cli/parse.h"

#include <CLI/CLI.hpp>
#include <charconv>
#include <cmath>
#include <system_error>
#include <type_traits>

#include "libavd/core/error.h"
#include "libavd/core/json.h"

namespace avd::cli {
namespace {

// The whole of [first, last) as a T (finite, for reals), or false.
template <class T>
bool Whole(const char* first, const char* last, T* out) {
  if (first == last) return false;
  const auto [end, ec] = std::from_chars(first, last, *out);
  if (ec != std::errc() || end != last) return false;
  if constexpr (std::is_floating_point_v<T>) return std::isfinite(*out);
  return true;
}

template <class T>
bool WholeText(const std::string& text, T* out) {
  return Whole(text.data(), text.data() + text.size(), out);
}

template <class T>
std::pair<T, T> ParsePair(const std::string& text, char sep, const std::string& component,
                          const std::string& flag, const std::string& form) {
  const auto cut = text.find(sep);
  T a{}, b{};
  if (cut != std::string::npos && Whole(text.data(), text.data() + cut, &a) &&
      Whole(text.data() + cut + 1, text.data() + text.size(), &b)) {
    return {a, b};
  }
  throw Error(component, StrCat(flag, " '", text, "': expected ", form), ErrorKind::kUsage);
}

template <class T>
std::string InRange(const std::string& text, T lo, T hi, const char* kind) {
  T v{};
  if (!WholeText(text, &v)) return StrCat("'", text, "' is not ", kind);
  if (v < lo || v > hi) return StrCat(text, " is outside [", lo, ", ", hi, "]");
  return "";
}

}  // namespace

nlohmann::json ReadConfigFile(const std::string& path) {
  try {
    return json::ParseFile(path);
  } catch (const Error& e) {
    throw Error(e.component(), e.message(), ErrorKind::kUsage);
  }
}

CLI::Validator RealIn(double lo, double hi) {
  return CLI::Validator(
      [lo, hi](std::string& text) { return InRange(text, lo, hi, "a finite number"); },
      StrCat("NUMBER in [", lo, ", ", hi, "]"));
}

CLI::Validator WholeIn(int64_t lo, int64_t hi) {
  return CLI::Validator(
      [lo, hi](std::string& text) { return InRange(text, lo, hi, "a whole number"); },
      StrCat("INT in [", lo, ", ", hi, "]"));
}

void TableFlags::Add(CLI::App& app, const std::vector<options::FieldInfo>& fields,
                     const nlohmann::json& defaults) {
  app_ = &app;
  for (const options::FieldInfo& f : fields) {
    if (f.flag.empty()) continue;
    fields_.push_back(f);
    const nlohmann::json& s = f.schema;
    const nlohmann::json& d = defaults.at(nlohmann::json::json_pointer("/" + f.key));
    if (s.value("type", "") == "boolean") {  // a switch: given, it sets the knob to true
      const std::string doc = StrCat(f.doc, " (config: ", options::Dotted(f.key), " = true)");
      app.add_flag(f.flag, doc);
      continue;
    }
    CLI::Option* opt = app.add_option(f.flag, text_[f.flag],
                                      StrCat(f.doc, " (config: ", options::Dotted(f.key), ")"));
    opt->default_str(d.is_string() ? d.get<std::string>() : d.dump());
    // The range is the type's name in --help ("INT in [1, 100000]"), said once.
    auto check = [opt](CLI::Validator v) {
      opt->type_name(v.get_description());
      opt->check(v.description(""));
    };
    if (s.contains("enum")) {
      check(CLI::IsMember(s["enum"].get<std::vector<std::string>>()));
    } else if (s.value("type", "") == "integer") {
      check(WholeIn(s["minimum"].get<int64_t>(), s["maximum"].get<int64_t>()));
    } else if (s.value("type", "") == "number") {
      // An open lower bound is refused by the table's Check; the flag's check is the closed one.
      const nlohmann::json& lo = s.contains("minimum") ? s["minimum"] : s["exclusiveMinimum"];
      check(RealIn(lo.get<double>(), s["maximum"].get<double>()));
    }
  }
}

nlohmann::json TableFlags::Overrides() const {
  nlohmann::json doc = nlohmann::json::object();
  for (const options::FieldInfo& f : fields_) {
    if (!app_ || app_->count(f.flag) == 0) continue;
    const std::string type = f.schema.value("type", "");
    if (type == "boolean") {
      doc[nlohmann::json::json_pointer("/" + f.key)] = true;
      continue;
    }
    const std::string& text = text_.at(f.flag);
    nlohmann::json value = text;
    if (type == "integer") {
      int64_t v = 0;
      WholeText(text, &v);  // the flag's check passed: it is a whole number in range
      value = v;
    } else if (type == "number") {
      double v = 0;
      WholeText(text, &v);
      value = v;
    }
    doc[nlohmann::json::json_pointer("/" + f.key)] = value;
  }
  return doc;
}

std::pair<int64_t, int64_t> ParseWholePair(const std::string& text, char sep,
                                           const std::string& component, const std::string& flag,
                                           const std::string& form) {
  return ParsePair<int64_t>(text, sep, component, flag, form);
}

std::pair<int, int> ParseShard(const std::string& text, const std::string& component) {
  const auto [k, n] = ParseWholePair(text, '/', component, "--shard", "K/N, e.g. 1/4");
  if (n < 1 || k < 1 || k > n) {
    throw Error(component,
                StrCat("--shard '", text, "': needs 1 <= K <= N (shard K of N, 1-based)"),
                ErrorKind::kUsage);
  }
  if (n > 1000000)
    throw Error(component, StrCat("--shard '", text, "': K and N are shard counts, not that many"),
                ErrorKind::kUsage);
  return {static_cast<int>(k), static_cast<int>(n)};
}

std::pair<double, double> ParseRealPair(const std::string& text, char sep,
                                        const std::string& component, const std::string& flag,
                                        const std::string& form) {
  return ParsePair<double>(text, sep, component, flag, form);
}

}  // namespace avd::cli
