// What every avd-* tool shares: --help, --version, -v/-q, one catch that maps avd::Error to
// the exit codes (0 ok, 1 failure, 2 usage, 3 some inputs rejected).
#pragma once

#include <functional>
#include <string>

#include "libavd/cli/cli_fwd.h"

namespace avd::cli {

// Builds the app (name, description, common flags), lets `configure` add the tool's options,
// parses argv and calls `run`, whose return value is the exit code. Errors are caught here:
// "avd-probe: error: media.reader: clip.mov: file is empty (0 bytes)" on stderr.
int RunTool(const std::string& name, const std::string& description, int argc, char** argv,
            const std::function<void(CLI::App&)>& configure, const std::function<int()>& run);

}  // namespace avd::cli
