#include "libavd/cli/parse.h"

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

std::pair<int64_t, int64_t> ParseWholePair(const std::string& text, char sep,
                                           const std::string& component, const std::string& flag,
                                           const std::string& form) {
  return ParsePair<int64_t>(text, sep, component, flag, form);
}

std::pair<double, double> ParseRealPair(const std::string& text, char sep,
                                        const std::string& component, const std::string& flag,
                                        const std::string& form) {
  return ParsePair<double>(text, sep, component, flag, form);
}

}  // namespace avd::cli
