#include "libavd/cli/parse.h"

#include <charconv>
#include <system_error>

#include "libavd/core/error.h"

namespace avd::cli {
namespace {

// The whole of [first, last) as a T, or false.
template <class T>
bool Whole(const char* first, const char* last, T* out) {
  if (first == last) return false;
  const auto [end, ec] = std::from_chars(first, last, *out);
  return ec == std::errc() && end == last;
}

template <class T>
std::pair<T, T> ParsePair(const std::string& text, char sep, const std::string& component, const std::string& flag,
                          const std::string& form) {
  const auto cut = text.find(sep);
  T a{}, b{};
  if (cut != std::string::npos && Whole(text.data(), text.data() + cut, &a) &&
      Whole(text.data() + cut + 1, text.data() + text.size(), &b)) {
    return {a, b};
  }
  throw Error(component, StrCat(flag, " '", text, "': expected ", form), ErrorKind::kUsage);
}

}  // namespace

std::pair<int64_t, int64_t> ParseWholePair(const std::string& text, char sep, const std::string& component,
                                           const std::string& flag, const std::string& form) {
  return ParsePair<int64_t>(text, sep, component, flag, form);
}

std::pair<double, double> ParseRealPair(const std::string& text, char sep, const std::string& component,
                                        const std::string& flag, const std::string& form) {
  return ParsePair<double>(text, sep, component, flag, form);
}

}  // namespace avd::cli
