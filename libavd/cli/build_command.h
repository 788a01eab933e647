// avd-build: raw sessions into the AVD dataset; `avd-build merge` joins shards.
#pragma once

#include <ostream>
#include <string>
#include <vector>

#include "libavd/cli/cli_fwd.h"
#include "libavd/dataset/build.h"

namespace avd::cli {

struct BuildCommandOptions {
  dataset::BuildOptions build;
  std::vector<std::string> sessions;
  std::string out;
  std::string config;
  std::string shard;     // "K/N"
  std::string split_by;  // sequence, object, session
  std::string cache;
  bool no_cache = false;
  bool json = false;
  CLI::App* merge = nullptr;
  std::vector<std::string> merge_shards;
  std::string merge_out;
};

void AddBuildOptions(CLI::App& app, BuildCommandOptions* options);
int RunBuild(BuildCommandOptions& options, std::ostream& out);

}  // namespace avd::cli
