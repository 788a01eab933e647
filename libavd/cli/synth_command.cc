#include "libavd/cli/synth_command.h"

#include <limits>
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
  o->app = &app;
  synth::SynthOptions& s = o->synth;
  app.add_option("--out", s.out_dir, "Session folder to write (replaced only with --force)")
      ->required();
  app.add_option("--clips", s.clips, "Number of clips")
      ->capture_default_str()
      ->check(WholeIn(1, 100000));
  app.add_option("--seed", s.seed, "Random seed: the same seed gives the same session")
      ->capture_default_str()
      ->check(WholeIn(0, std::numeric_limits<int64_t>::max()));
  app.add_option("--fps", s.fps, "Frame rate")->capture_default_str()->check(RealIn(1, 1000));
  app.add_option("--duration-s", s.duration_s, "Clip length in seconds")
      ->capture_default_str()
      ->check(RealIn(0.5, 60));
  app.add_option("--size", o->size, "Frame size WxH (default 1280x720)");
  app.add_option("--range-m", o->range, "Anchor range MIN:MAX in metres (default 2:65)");
  app.add_option("--materials", o->materials,
                 "Comma-separated materials (default wood,metal,foam,rubber,plastic,paper)");
  app.add_option("--config", o->config,
                 "synth.json with any other knob (schemas/synth-config.schema.json)");
  app.add_option("--audio", o->audio, "Audio codec in the clips: aac (default), pcm, float")
      ->check(CLI::IsMember({"aac", "pcm", "float"}));
  app.add_option("--jobs", s.jobs, "Clips rendered at once (default: one per core)")
      ->check(WholeIn(0, 1024));
  app.add_flag("--force", s.force, "Replace an existing --out folder");
  app.add_flag("--json", o->json, "Print a JSON summary");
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
    synth::SynthOptions from_file = s;
    synth::ApplySynthConfig(ReadConfigFile(o.config), &from_file);
    auto given = [&](const char* flag) { return o.app && o.app->count(flag) > 0; };
    if (!given("--clips")) s.clips = from_file.clips;
    if (!given("--seed")) s.seed = from_file.seed;
    if (!given("--fps")) s.fps = from_file.fps;
    if (!given("--duration-s")) s.duration_s = from_file.duration_s;
    const synth::SynthOptions keep = s;
    s = from_file;
    s.out_dir = keep.out_dir;
    s.force = keep.force;
    s.jobs = keep.jobs;
    s.clips = keep.clips;
    s.seed = keep.seed;
    s.fps = keep.fps;
    s.duration_s = keep.duration_s;
    s.also_read.push_back(o.config);
  }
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
  if (!o.audio.empty()) s.audio_codec = o.audio;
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
