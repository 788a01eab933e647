// avd-augment --dataset D --out D2 --count N: multi-collision sequences cut and pasted from D.
#include <iostream>

#include "libavd/cli/augment_command.h"
#include "libavd/cli/tool.h"

int main(int argc, char** argv) {
  avd::cli::AugmentCommandOptions options;
  return avd::cli::RunTool(
      "avd-augment",
      "Grow an AVD dataset with multi-collision sequences: objects and their impact sounds cut "
      "from one sequence and pasted into another of the same split, with exact audio shifts.",
      argc, argv, [&](CLI::App& app) { avd::cli::AddAugmentOptions(app, &options); },
      [&] { return avd::cli::RunAugment(options, std::cout); });
}
