// avd-augment: multi-collision sequences cut and pasted from an AVD dataset (docs/augment.md).
#pragma once

#include <ostream>
#include <string>
#include <vector>

#include "libavd/augment/augment.h"
#include "libavd/augment/pairs.h"
#include "libavd/cli/cli_fwd.h"
#include "libavd/cli/parse.h"

namespace avd::cli {

struct AugmentCommandOptions {
  augment::AugmentOptions augment;
  std::string dataset, out, config, events, shard;
  bool json = false;
  TableFlags knobs;  // --seed, --store, --feather-px from the table
  CLI::App* pairs_cmd = nullptr;
  CLI::App* merge = nullptr;
  std::vector<std::string> merge_shards;
  std::string merge_out;
  augment::PairsOptions pairs;
  std::string pairs_dataset, pairs_out, pairs_shard;
  CLI::App* pairs_merge = nullptr;  // avd-augment pairs merge SHARDS --out P
};

void AddAugmentOptions(CLI::App& app, AugmentCommandOptions* options);
int RunAugment(AugmentCommandOptions& options, std::ostream& out);

}  // namespace avd::cli
