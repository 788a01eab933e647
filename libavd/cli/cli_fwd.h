// CLI11's types as the avd-* headers name them: by reference or pointer only, so that a tool's
// main.cc and the tests that include these headers do not compile CLI11 (2.1 is header-only:
// 19 s of GCC per file at -O2 -g, most of it the namespace-scope validators every includer
// constructs). The .cc files that build options include <CLI/CLI.hpp> themselves.
#pragma once

namespace CLI {
class App;
class Validator;
}  // namespace CLI
