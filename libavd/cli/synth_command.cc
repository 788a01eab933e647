#include "libavd/cli/synth_command.h"

#include <CLI/CLI.hpp>
#include <iostream>
#include <sstream>
#include <tuple>
#include <utility>

#include "libavd/cli/parse.h"
#include "libavd/core/error.h"
#include "libavd/core/json.h"

namespace avd::cli {
namespace {
constexpr const char* kComponent = "avd-synth";

std::vector<std::string> Split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, sep)) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}
}  // namespace

void AddSynthOptions(CLI::App& app, SynthCommandOptions* o) {
  synth::SynthOptions& s = o->synth;
  app.add_option("--out", s.out_dir, "Session folder to write (replaced only with --force)")
      ->required();
  o->knobs.Add(app, synth::SynthOptionTable().Fields(), synth::SynthConfigJson(s));
  app.add_option("--size", o->size, "Frame size WxH (default 1280x720)");
  app.add_option("--range-m", o->range, "Anchor range MIN:MAX in metres (default 2:65)");
  app.add_option("--materials", o->materials,
                 "Comma-separated materials (default wood,metal,foam,rubber,plastic,paper)");
  app.add_option("--config", o->config,
                 "synth.json with any other knob (schemas/synth-config.schema.json)");
  app.add_option("--jobs", s.jobs, "Clips rendered at once (default: one per core)")
      ->check(WholeIn(0, 1024));
  app.add_flag("--force", s.force, "Replace an existing --out folder");
  app.add_flag("--json", o->json, "Print a JSON summary");
  app.add_flag_callback(
      "--config-schema",
      [] {
        std::cout << synth::SynthOptionTable().Schema().dump(2) << "\n";
        throw CLI::Success();
      },
      "Print the synth.json schema (every knob, its range, doc and default) and exit");
  app.footer(
      "Writes DIR/session.json, DIR/clips/*.mov, DIR/lidar/scan_000.lvx, DIR/zed/*_depth.png,\n"
      "DIR/truth.json and DIR/truth/*_masks.json. Knobs and their defaults: docs/synth.md.\n\n"
      "Examples:\n"
      "  avd-synth --out s --clips 6 --seed 1\n"
      "  avd-synth --out far --clips 20 --range-m 30:65 --materials wood,metal --config "
      "synth.json\n");
}

int RunSynth(SynthCommandOptions& o, std::ostream& out) {
  synth::SynthOptions s = o.synth;
  // Precedence: defaults, then the config file, then the flags given on the command line.
  if (!o.config.empty()) {
    synth::ApplySynthConfig(ReadConfigFile(o.config), &s);
    s.also_read.push_back(o.config);
  }
  synth::SynthOptionTable().Apply(o.knobs.Overrides(), &s, "command line");
  if (!o.size.empty()) {
    const char* form = "WIDTHxHEIGHT in whole pixels, e.g. 1280x720";
    const auto [w, h] = ParseWholePair(o.size, 'x', kComponent, "--size", form);
    if (w < 1 || h < 1 || w > 100000 || h > 100000) {
      throw Error(kComponent, StrCat("--size '", o.size, "': expected ", form), ErrorKind::kUsage);
    }
    s.width = static_cast<int>(w);
    s.height = static_cast<int>(h);
  }
  if (!o.range.empty())
    std::tie(s.range_min_m, s.range_max_m) =
        ParseRealPair(o.range, ':', kComponent, "--range-m", "MIN:MAX, e.g. 2:65");
  if (!o.materials.empty()) s.materials = Split(o.materials, ',');
  const synth::SynthSummary sum = synth::GenerateSession(s);
  if (o.json) {
    out << nlohmann::json{{"out", sum.out_dir.string()},
                          {"clips", sum.clips},
                          {"events", sum.events},
                          {"seconds", sum.seconds}}
               .dump()
        << "\n";
  } else {
    char secs[32];
    std::snprintf(secs, sizeof(secs), "%.1f", sum.seconds);
    out << "avd-synth: " << sum.clips << " clips, " << sum.events << " events in " << secs
        << " s -> " << sum.out_dir.string() << "\n";
  }
  return 0;
}

}  // namespace avd::cli
