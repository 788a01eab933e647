// avd-synth: synthetic recording sessions with exact ground truth.
#pragma once

#include <ostream>
#include <string>

#include "libavd/cli/cli_fwd.h"
#include "libavd/cli/parse.h"
#include "libavd/synth/session.h"

namespace avd::cli {

struct SynthCommandOptions {
  synth::SynthOptions synth;
  std::string config;     // synth.json
  std::string size;       // "1280x720"
  std::string range;      // "2:65"
  std::string materials;  // "wood,metal"
  TableFlags knobs;  // --clips, --seed, --fps, --duration-s, --audio: the options table's flags
  bool json = false;
};

void AddSynthOptions(CLI::App& app, SynthCommandOptions* options);
int RunSynth(SynthCommandOptions& options, std::ostream& out);

}  // namespace avd::cli
