// avd-build --session DIR ... --out DATASET; avd-build merge SHARDS... --out DATASET.
#include <iostream>

#include "libavd/cli/build_command.h"
#include "libavd/cli/tool.h"

int main(int argc, char** argv) {
  avd::cli::BuildCommandOptions options;
  return avd::cli::RunTool(
      "avd-build",
      "Assemble the AVD dataset from raw recording sessions: lidar/ZED ground truth, leakage-free "
      "splits, HDF5 and a dataset card.",
      argc, argv, [&](CLI::App& app) { avd::cli::AddBuildOptions(app, &options); },
      [&] { return avd::cli::RunBuild(options, std::cout); });
}
