// Number pairs on the command line ("1280x720", "2:65", "1/4"): exactly two fields around one
// separator, each wholly a number of the asked kind ("12x", "1280xx720", "1e3x720" for whole
// numbers, " 3/4" are refused), else a usage error naming the flag and the expected form.
#pragma once

#include <cstdint>
#include <string>
#include <utility>

namespace avd::cli {

std::pair<int64_t, int64_t> ParseWholePair(const std::string& text, char sep, const std::string& component,
                                           const std::string& flag, const std::string& form);
std::pair<double, double> ParseRealPair(const std::string& text, char sep, const std::string& component,
                                        const std::string& flag, const std::string& form);

}  // namespace avd::cli
