// Numbers as people read them in reports and summaries: a fixed count of decimals.
#pragma once

#include <cstdio>
#include <string>

namespace avd {

// v with `digits` decimals ("%.*f"), with its sign always shown when `sign` ("%+.*f").
inline std::string Fixed(double v, int digits, bool sign = false) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), sign ? "%+.*f" : "%.*f", digits, v);
  return buf;
}

}  // namespace avd
