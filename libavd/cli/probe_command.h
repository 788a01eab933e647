// avd-probe: a clip's timing facts (design §1).
#pragma once

#include <ostream>
#include <string>

#include "libavd/cli/cli_fwd.h"
#include "libavd/media/probe.h"

namespace avd::cli {

struct ProbeCommandOptions {
  std::string clip;
  bool frames = false;
  bool json = false;
  bool no_decode = false;
};

void AddProbeOptions(CLI::App& app, ProbeCommandOptions* options);
// Probes and prints to `out`; returns the exit code.
int RunProbe(const ProbeCommandOptions& options, std::ostream& out);

// The human-readable report.
std::string FormatProbeText(const media::ProbeResult& result, bool with_frames);

}  // namespace avd::cli
