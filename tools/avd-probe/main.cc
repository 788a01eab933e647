// avd-probe CLIP [--frames] [--json]: the timing facts of a clip.
#include <iostream>

#include "libavd/cli/probe_command.h"
#include "libavd/cli/tool.h"

int main(int argc, char** argv) {
  avd::cli::ProbeCommandOptions options;
  return avd::cli::RunTool(
      "avd-probe",
      "Show a clip's timing facts: per-stream start, every frame's PTS, audio priming, VFR, "
      "device, and the audio-minus-video start offset.",
      argc, argv, [&](CLI::App& app) { avd::cli::AddProbeOptions(app, &options); },
      [&] { return avd::cli::RunProbe(options, std::cout); });
}
