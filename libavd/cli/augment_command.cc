#include "libavd/cli/augment_command.h"

#include <iostream>

#include "libavd/cli/parse.h"
#include "libavd/core/error.h"

namespace avd::cli {
namespace {
constexpr const char* kComponent = "avd-augment";

void PrintReport(const augment::AugmentReport& r, bool as_json, std::ostream& out) {
  if (as_json) {
    out << r.ToJson().dump() << "\n";
    return;
  }
  int total = 0;
  for (const auto& [split, n] : r.sequences) total += n;
  char line[160];
  std::snprintf(line, sizeof(line), "%d sequences (train %d, val %d, test %d), %d events", total,
                r.sequences.count("train") ? r.sequences.at("train") : 0,
                r.sequences.count("val") ? r.sequences.at("val") : 0,
                r.sequences.count("test") ? r.sequences.at("test") : 0, r.events);
  char speed[96];
  std::snprintf(speed, sizeof(speed), "in %.1f s (%.1f sequences/s), %.1f MB", r.seconds,
                r.seconds > 0 ? total / r.seconds : 0.0, r.bytes / 1e6);
  out << "avd-augment: " << line << ", " << r.dropped_occluded << " dropped as occluded, " << speed
      << " -> " << r.out.string() << "\n";
}
}  // namespace

void AddAugmentOptions(CLI::App& app, AugmentCommandOptions* o) {
  augment::AugmentOptions& a = o->augment;
  app.add_option("--dataset", o->dataset, "Source AVD dataset (avd-build's)")->required();
  app.add_option("--out", o->out, "Augmented dataset folder to write (replaced whole at the end)")
      ->required();
  app.add_option("--count", a.count, "Augmented sequences to make, over the splits")
      ->required()
      ->check(WholeIn(1, 100000000));
  o->knobs.Add(app, augment::AugmentOptionTable().Fields(), augment::AugmentConfigJson(a));
  app.add_option("--events", o->events, "Events per sequence MIN:MAX (default 2:4)");
  app.add_option("--config", o->config,
                 "augment.json with any other knob (schemas/augment-config.schema.json)");
  app.add_option("--jobs", a.jobs, "Sequences made at once (default: one per core)")
      ->check(WholeIn(0, 1024));
  app.add_flag("--json", o->json, "Print a JSON report");
  app.add_flag_callback(
      "--config-schema",
      [] {
        std::cout << augment::AugmentOptionTable().Schema().dump(2) << "\n";
        throw CLI::Success();
      },
      "Print the augment.json schema (every knob, its range, doc and default) and exit");
  app.footer(
      "Writes OUT/{train,val,test}.h5 and OUT/dataset.json (docs/augment.md); sources and bases\n"
      "always come from the same split. Exit codes: 0 ok, 1 failure, 2 usage.\n\n"
      "Examples:\n"
      "  avd-augment --dataset avd --out avd-aug --count 1000 --seed 1\n"
      "  avd-augment --dataset avd --out avd-aug --count 200 --events 2:3 --store full\n");
}

int RunAugment(AugmentCommandOptions& o, std::ostream& out) {
  augment::AugmentOptions a = o.augment;
  if (!o.config.empty()) {
    augment::ApplyAugmentConfig(ReadConfigFile(o.config), &a);
    a.also_read.push_back(o.config);
  }
  augment::ApplyAugmentConfig(o.knobs.Overrides(), &a);
  if (!o.events.empty()) {
    const auto [lo, hi] =
        ParseWholePair(o.events, ':', kComponent, "--events", "MIN:MAX, e.g. 2:4");
    if (lo < 2 || hi < lo || hi > 64) {
      throw Error(kComponent, StrCat("--events '", o.events, "': needs 2 <= MIN <= MAX <= 64"),
                  ErrorKind::kUsage);
    }
    a.events_min = static_cast<int>(lo);
    a.events_max = static_cast<int>(hi);
  }
  a.dataset = o.dataset;
  a.out = o.out;
  const augment::AugmentReport r = augment::Augment(a);
  PrintReport(r, o.json, out);
  return 0;
}

}  // namespace avd::cli
