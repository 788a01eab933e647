// avd-bench-onset: the audio onset detector alone on the synth's soundtracks (no video), so that
// its parameters can be chosen in seconds rather than in the minutes a full session takes
// (issue "in the wild", deliverable 2; the full sessions of scripts/bench-accuracy.sh --impacts
// are the measurement that counts). The clips are planned and their audio rendered exactly as
// avd-synth does it (float samples, or through AAC with --aac); each audible event's onset is
// detected in a window from 30 ms before its truth (or 30 ms after the previous event's sound) to
// 60 ms after it, which measures the onset's refinement, not the pairing of sounds to contacts.
//   avd-bench-onset [--impacts DIR] [--clips N] [--seed S] [--attack K] [--aac] [--json]
// Prints the |error| median and p90 per recording, per material and per half of the bank (files
// at even and odd places in name order: one half chooses parameters, the other is held out);
// and, per half and material, the hearing bound (how long after the 2 % truth each sound first
// stands as loud as its background in the detector's band, EventTruth::band_audible_lag_s) with
// the detector's error past that bound.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>

#include "libavd/cli/tool.h"
#include "libavd/core/error.h"
#include "libavd/core/stats.h"
#include "libavd/media/audio_reader.h"
#include "libavd/media/clip_writer.h"
#include "libavd/pipeline/audio_onset.h"
#include "libavd/synth/audio.h"
#include "libavd/synth/session.h"

namespace {
using nlohmann::json;

struct Options {
  std::string impacts;
  int clips = 240;
  uint64_t seed = 11;
  double attack = 0;
  bool aac = false;
  bool json_out = false;
  std::string events_csv;             // one row per audible event, to look at single misses
  avd::pipeline::OnsetOptions onset;  // the first-arrival knobs can be set from the command line
};

// The soundtrack as a clip holds it: through the AAC encoder and decoder when asked (its
// pre-echo and band limit are part of what the detector meets), else the float samples.
avd::media::AudioBuffer AsRecorded(const std::vector<float>& audio, int rate_hz, bool aac) {
  avd::media::AudioBuffer out;
  if (!aac) {
    out.samples = audio;
    out.sample_rate_hz = rate_hz;
    out.channels = 1;
    return out;
  }
  const std::filesystem::path tmp = std::filesystem::temp_directory_path() /
                                    ("avd-bench-onset-" + std::to_string(getpid()) + ".mov");
  avd::media::ClipWriterOptions w;
  w.audio_codec = avd::media::AudioCodec::kAac;
  w.sample_rate_hz = rate_hz;
  {
    avd::media::ClipWriter writer(tmp, w);
    writer.WriteAudio(audio);
    writer.Finish();
  }
  out = avd::media::ReadAudio(tmp.string());
  std::filesystem::remove(tmp);
  return out;
}

// |error| median, p90 and max, and the signed median (avd::Percentile: numpy's definition).
json Stats(const std::vector<double>& err_ms) {
  if (err_ms.empty()) return {{"n", 0}};
  std::vector<double> a;
  for (double e : err_ms) a.push_back(std::abs(e));
  return {{"n", a.size()},
          {"median_abs_ms", avd::Percentile(a, 50)},
          {"p90_abs_ms", avd::Percentile(a, 90)},
          {"max_abs_ms", *std::max_element(a.begin(), a.end())},
          {"median_ms", avd::Median(err_ms)}};
}

void PrintTable(const json& out, int missed) {
  for (const char* name : {"file", "half", "snr", "material", "bound", "excess"}) {
    if (!out.contains(name)) continue;
    std::cout << name
              << (std::string(name) == "bound"    ? " (truth to as loud as the band's background)"
                  : std::string(name) == "excess" ? " (error minus that bound)"
                                                  : "")
              << "\n";
    for (const auto& [k, s] : out[name].items()) {
      std::printf("  %-26s n=%4d median %7.3f  p90 %7.3f  max %8.3f  signed median %7.3f ms\n",
                  k.c_str(), s["n"].get<int>(), s["median_abs_ms"].get<double>(),
                  s["p90_abs_ms"].get<double>(), s["max_abs_ms"].get<double>(),
                  s["median_ms"].get<double>());
    }
  }
  std::printf("all: n=%d median %.3f p90 %.3f ms; missed %d\n", out["all"]["n"].get<int>(),
              out["all"]["median_abs_ms"].get<double>(), out["all"]["p90_abs_ms"].get<double>(),
              missed);
  std::printf("false alarms: %d of %d 50 ms windows of ambient noise alone\n",
              out["false_alarms"].get<int>(), out["quiet_windows"].get<int>());
  for (const auto& [k, n] : out["missed_by_material"].items())
    std::printf("  missed %s: %d\n", k.c_str(), n.get<int>());
}

int Run(const Options& opt) {
  avd::synth::SynthOptions o;
  o.out_dir = "unused";
  o.clips = opt.clips;
  o.seed = opt.seed;
  o.impacts_dir = opt.impacts;
  o.modal_attack_contacts = opt.attack;
  avd::synth::SessionPlan plan = avd::synth::PlanSession(o);
  const avd::pipeline::OnsetDetector detector(opt.onset);
  std::map<std::string, std::vector<double>> by_file, by_material, by_half, by_snr;
  // The hearing bound (EventTruth::band_audible_lag_s: when the event's own sound first stands
  // as loud as its background in the detector's band) and the detector's error past it.
  std::map<std::string, std::vector<double>> bound, excess;
  std::vector<double> all;
  int missed = 0;
  std::ofstream events;
  if (!opt.events_csv.empty()) {
    events.open(opt.events_csv);
    if (!events) throw avd::Error("avd-bench-onset", opt.events_csv + ": cannot write");
    events << "clip,file,material,snr_db,t_truth_s,t_onset_s,err_ms,confidence,band_snr_db,"
              "audible_lag_ms\n";
  }
  std::map<std::string, int> missed_by;  // audible events heard as nothing: per material, file, SNR
  for (avd::synth::ClipPlan& c : plan.clips) {
    const avd::media::AudioBuffer audio = AsRecorded(
        avd::synth::RenderClipAudio(&c, {o.sample_rate_hz, o.audio_noise, true, true, true,
                                         plan.impacts.get(), opt.attack, opt.onset.highpass_hz}),
        o.sample_rate_hz, opt.aac);
    double prev = -1e9;
    for (const avd::synth::EventTruth& e : c.events) {
      const double snr_db = c.noise_rms > 0 ? 20 * std::log10(e.peak_level / c.noise_rms) : 120;
      const double t = e.t_sound_s;
      const double wb = std::max(t - 0.03, prev + 0.03);
      prev = t;
      if (snr_db < o.audible_snr_db || wb >= t) continue;
      const avd::pipeline::Onset on =
          detector.Detect(audio.samples, audio.sample_rate_hz, audio.t0_s, wb, t + 0.06);
      const std::string name =
          e.recording >= 0 ? plan.impacts->recordings()[static_cast<size_t>(e.recording)].name
                           : std::string("modal");
      if (events.is_open()) {
        char row[200];
        std::snprintf(row, sizeof(row), "%.2f,%.6f,%.6f,%.3f,%.2f,%.2f,%.3f\n", snr_db, t, on.t_s,
                      on.confidence > 0 ? (on.t_s - t) * 1e3 : NAN, on.confidence, e.band_snr_db,
                      e.band_audible_lag_s * 1e3);
        events << c.id << "," << name << "," << c.material->name << "," << row;
      }
      if (on.confidence <= 0) {
        ++missed;
        ++missed_by[c.material->name];
        if (e.recording >= 0) ++missed_by[name];
        ++missed_by[snr_db < 15 ? "snr 9-15 dB" : snr_db < 25 ? "snr 15-25 dB" : "snr >= 25 dB"];
        continue;
      }
      const double err_ms = (on.t_s - t) * 1e3;
      const std::string half = e.recording < 0 ? "modal" : e.recording % 2 == 0 ? "even" : "odd";
      by_file[name].push_back(err_ms);
      by_material[c.material->name].push_back(err_ms);
      by_half[half].push_back(err_ms);
      by_material[half + "/" + c.material->name].push_back(err_ms);
      // Peak over the noise RMS: the 2 % onset truth is under the noise RMS below 34 dB.
      const char* snr_bin = snr_db < 15   ? "a: 9-15 dB"
                            : snr_db < 25 ? "b: 15-25 dB"
                            : snr_db < 35 ? "c: 25-35 dB"
                                          : "d: >= 35 dB";
      by_snr[half + "/" + snr_bin].push_back(err_ms);
      if (std::isfinite(e.band_audible_lag_s)) {
        bound[half + "/" + c.material->name].push_back(e.band_audible_lag_s * 1e3);
        excess[half + "/" + c.material->name].push_back(err_ms - e.band_audible_lag_s * 1e3);
        bound[half].push_back(e.band_audible_lag_s * 1e3);
        excess[half].push_back(err_ms - e.band_audible_lag_s * 1e3);
      }
      all.push_back(err_ms);
    }
  }
  // False alarms: the same clips' ambient noise alone (wind gusts, pink background; no impact,
  // no distractor), 50 ms windows every 100 ms: a detection there is a sound that is not.
  int quiet_windows = 0, false_alarms = 0;
  for (avd::synth::ClipPlan c : plan.clips) {
    c.events.clear();
    c.sounds.clear();
    const avd::media::AudioBuffer noise =
        AsRecorded(avd::synth::RenderClipAudio(
                       &c, {o.sample_rate_hz, o.audio_noise, false, false, false, nullptr, 0.0}),
                   o.sample_rate_hz, opt.aac);
    for (double t = 0.2; t + 0.15 < c.duration_s; t += 0.1) {
      ++quiet_windows;
      false_alarms +=
          detector.Detect(noise.samples, noise.sample_rate_hz, noise.t0_s, t, t + 0.05).confidence >
                  0
              ? 1
              : 0;
    }
  }
  json out = {{"all", Stats(all)},
              {"missed", missed},
              {"missed_by_material", missed_by},
              {"quiet_windows", quiet_windows},
              {"false_alarms", false_alarms}};
  for (const auto* group : {&by_file, &by_material, &by_half, &by_snr, &bound, &excess}) {
    const char* name = group == &by_file       ? "file"
                       : group == &by_material ? "material"
                       : group == &by_half     ? "half"
                       : group == &by_snr      ? "snr"
                       : group == &bound       ? "bound"
                                               : "excess";
    for (const auto& [k, v] : *group) out[name][k] = Stats(v);
  }
  if (opt.json_out) {
    std::cout << out.dump(2) << "\n";
  } else {
    PrintTable(out, missed);
  }
  return 0;
}
}  // namespace

int main(int argc, char** argv) {
  Options opt;
  return avd::cli::RunTool(
      "avd-bench-onset", "the onset detector alone on the synth's soundtracks", argc, argv,
      [&](CLI::App& app) {
        app.add_option("--impacts", opt.impacts, "Folder of impact recordings (default: modal)");
        app.add_option("--clips", opt.clips, "Clips planned (default 240)");
        app.add_option("--seed", opt.seed, "Session seed (default 11)");
        app.add_option("--attack", opt.attack, "audio.modal_attack_contacts (default 0)");
        app.add_flag("--aac", opt.aac, "Through AAC, as avd-synth's default clips");
        avd::pipeline::OnsetOptions& on = opt.onset;
        app.add_option("--first-arrival", on.first_arrival, "OnsetOptions::first_arrival");
        app.add_option("--arrival-window-ms", on.arrival_window_ms, "OnsetOptions");
        app.add_option("--arrival-back-ms", on.arrival_back_ms, "OnsetOptions");
        app.add_option("--arrival-gap-ms", on.arrival_gap_ms, "OnsetOptions");
        app.add_option("--arrival-margin-db", on.arrival_margin_db, "OnsetOptions");
        app.add_option("--arrival-bg-percentile", on.arrival_bg_percentile, "OnsetOptions");
        app.add_option("--arrival-step-db", on.arrival_step_db, "OnsetOptions");
        app.add_option("--highpass-hz", on.highpass_hz, "OnsetOptions");
        app.add_option("--band-z", on.band_z, "OnsetOptions");
        app.add_option("--band-lowest-hz", on.band_lowest_hz, "OnsetOptions");
        app.add_flag("--json", opt.json_out, "Print JSON");
        app.add_option("--events", opt.events_csv, "Write one CSV row per audible event here");
      },
      [&] { return Run(opt); });
}
