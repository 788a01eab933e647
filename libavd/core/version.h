#pragma once

#include <string>

namespace avd {

// "0.1.0" (from CMake's project version) plus the git commit when built from a checkout.
std::string VersionString();

}  // namespace avd
