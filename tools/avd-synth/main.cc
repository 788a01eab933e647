// avd-synth --out DIR [--clips N] [--seed S] ...: a synthetic session with exact truth.
#include <iostream>

#include "libavd/cli/synth_command.h"
#include "libavd/cli/tool.h"

int main(int argc, char** argv) {
  avd::cli::SynthCommandOptions options;
  return avd::cli::RunTool(
      "avd-synth",
      "Generate a synthetic recording session (clips, lidar scan, ZED depth, manifest) whose truth "
      "is known to the microsecond.",
      argc, argv, [&](CLI::App& app) { avd::cli::AddSynthOptions(app, &options); },
      [&] { return avd::cli::RunSynth(options, std::cout); });
}
