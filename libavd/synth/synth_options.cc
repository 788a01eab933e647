// SynthOptions: its one table of config knobs (synth.json, schemas/synth-config.schema.json), the
// apply and to-JSON derived from it, and the rules across fields.
#include <limits>

#include "libavd/core/error.h"
#include "libavd/core/options.h"
#include "libavd/synth/catalogue.h"
#include "libavd/synth/session.h"

namespace avd::synth {
using nlohmann::json;

namespace {
constexpr const char* kOptions = "synth.options";
using O = SynthOptions;
using options::Above;
using options::In;

void SceneKnobs(options::Table<O>& t) {
  const options::Range prob = In(0, 1);
  const options::Range span = In(-1000, 1000);
  t.Number(
      "scene/visual_distractor_prob", [](O & o) -> auto& { return o.visual_distractor_prob; }, prob,
      "chance of a moving distractor in a clip");
  t.Whole(
      "scene/clips_per_anchor", [](O & o) -> auto& { return o.clips_per_anchor; }, In(1, 100000),
      "clips filmed at one anchor (one range and azimuth)");
  t.Pair(
      "scene/temperature_c", [](O & o) -> auto& { return o.temperature_min_c; },
      [](O & o) -> auto& { return o.temperature_max_c; }, span,
      "air temperature range in C, drawn per session (the speed of sound follows it)");
  t.Number(
      "scene/throw_prob", [](O & o) -> auto& { return o.throw_prob; }, prob,
      "chance an event is a throw onto the ground rather than a hit");
  t.Pair(
      "scene/contact_frac", [](O & o) -> auto& { return o.contact_min_frac; },
      [](O & o) -> auto& { return o.contact_max_frac; }, span,
      "first contact within this share of the clip");
  t.Number(
       "scene/events_per_minute", [](O & o) -> auto& { return o.events_per_minute; }, In(0, 60),
       "0: each clip one throw; N > 0: each clip a long recording with a throw every 60/N s at "
       "the anchors in turn, one fixed camera seeing them all")
      .Flag("--events-per-minute");
  t.Whole(
       "scene/anchors", [](O & o) -> auto& { return o.anchors; }, In(0, 1000),
       "anchors in the session (0: clips / clips_per_anchor; long recordings 4)")
      .Flag("--anchors");
  t.Bool(
       "scene/soft_contacts", [](O & o) -> auto& { return o.soft_contacts; },
       "objects squash over their material's contact duration (foam 3 ms), the centre going on "
       "down while the lowest point has stopped")
      .Flag("--soft-contacts");
  t.Number(
      "lidar/scan_s", [](O & o) -> auto& { return o.lidar_scan_s; }, Above(0, 60),
      "length of the LVX scan");
  t.Number(
      "lidar/range_noise_m", [](O & o) -> auto& { return o.lidar_range_noise_m; }, In(0, 10),
      "range noise of a lidar point (sigma)");
  t.Bool(
      "zed/enabled", [](O & o) -> auto& { return o.zed; }, "write ZED depth maps");
  t.Number(
      "zed/disparity_noise_px", [](O & o) -> auto& { return o.zed_disparity_noise_px; }, In(0, 100),
      "ZED disparity noise (sigma, pixels)");
}

// The impact sounds: modal synthesis or recordings (docs/synth.md, "Recorded impacts").
void ImpactKnobs(options::Table<O>& t) {
  t.Custom(
       "audio/impacts", {{"type", "string"}},
       [](const json& j, O& o) { o.impacts_dir = j.get<std::string>(); },
       [](const O& o) { return json(o.impacts_dir); },
       "folder of impact recordings (FLAC/WAV) the events draw from; empty: modal synthesis")
      .Flag("--impacts");
  const json files = {{"type", "array"}, {"items", {{"type", "string"}}}, {"minItems", 1}};
  t.Custom(
      "audio/impacts_map",
      {{"type", "object"},
       {"propertyNames", {{"enum", {"wood", "metal", "foam", "rubber", "plastic", "paper"}}}},
       {"additionalProperties", files}},
      [](const json& j, O& o) {
        o.impacts_map = j.get<std::map<std::string, std::vector<std::string>>>();
      },
      [](const O& o) { return json(o.impacts_map); },
      "material -> recordings (file names in audio/impacts) it draws from; a material not named "
      "draws from every file");
  t.Number(
      "audio/impact_onset_frac", [](O & o) -> auto& { return o.impact_onset_frac; }, In(1e-4, 0.5),
      "a recording's onset truth: its first sample over this share of its peak");
  t.Number(
      "audio/modal_attack_contacts", [](O & o) -> auto& { return o.modal_attack_contacts; },
      In(0, 100),
      "modal sounds rise (raised cosine) over this many contact durations; 0: the force pulse "
      "alone");
}

void AudioKnobs(options::Table<O>& t) {
  const options::Range prob = In(0, 1);
  t.OneOf(
       "audio/codec", [](O & o) -> auto& { return o.audio_codec; }, {"aac", "pcm", "float"},
       "audio codec in the clips (pcm: 16-bit)")
      .Flag("--audio");
  t.Whole(
      "audio/sample_rate_hz", [](O & o) -> auto& { return o.sample_rate_hz; }, In(8000, 192000),
      "audio sample rate");
  t.Number(
      "audio/snr_2m_db", [](O & o) -> auto& { return o.snr_2m_db; }, In(-60, 120),
      "impact peak of a 3 m/s wood hit at 2 m over the noise RMS (10 dB at 65 m)");
  t.Number(
      "audio/audible_snr_db", [](O & o) -> auto& { return o.audible_snr_db; }, In(-60, 120),
      "events whose sound peaks less over the noise are marked inaudible");
  t.Number(
      "audio/audible_band_hz", [](O & o) -> auto& { return o.audible_band_hz; }, In(0, 20000),
      "the band audibility is measured in: each event's sound high-passed here against the rest "
      "of the track in the 60 ms before it (the onset detector's 300 Hz); 0: broadband against "
      "the noise alone");
  t.Number(
      "audio/wind_share", [](O & o) -> auto& { return o.wind_share; }, prob,
      "share of the noise that is wind (low-frequency gusts)");
  t.Bool(
      "audio/noise", [](O & o) -> auto& { return o.audio_noise; }, "add background noise");
  t.Number(
      "audio/distractor_prob", [](O & o) -> auto& { return o.sound_distractor_prob; }, prob,
      "chance of an off-screen impact sound in a clip");
  t.Number(
      "audio/reverb_prob", [](O & o) -> auto& { return o.reverb_prob; }, prob,
      "chance a clip is reverberant");
  t.Number(
      "audio/reverb_rt60_s", [](O & o) -> auto& { return o.reverb_rt60_s; }, Above(0, 10),
      "reverberation time of a reverberant clip");
  t.Number(
       "audio/drift_ppm", [](O & o) -> auto& { return o.audio_drift_ppm; }, In(-1000, 1000),
       "the audio clock's drift against the video clock (ppm; + runs fast): a sound heard at t "
       "is stamped at t (1 + ppm 1e-6); truth's t_sound_s says the stamped time")
      .Flag("--audio-drift-ppm");
  t.Pair(
      "audio/t_hw_s", [](O & o) -> auto& { return o.t_hw_min_s; },
      [](O & o) -> auto& { return o.t_hw_max_s; }, In(-1000, 1000),
      "range of the session's audio-video hardware offset (the tools' t_hw_s sign)");
  t.Number(
      "audio/t_hw_jitter_s", [](O & o) -> auto& { return o.t_hw_jitter_s; }, In(0, 1),
      "per-clip jitter of the hardware offset (sigma)");
  ImpactKnobs(t);
}

options::Table<O> MakeTable() {
  options::Table<O> t(kOptions,
                      "avd-synth --config file; every key optional, command-line flags win",
                      "https://fbdepth.example/schemas/synth-config.schema.json");
  t.Whole(
       "clips", [](O & o) -> auto& { return o.clips; }, In(1, 100000), "number of clips")
      .Flag("--clips");
  t.Whole(
       "seed", [](O & o) -> auto& { return o.seed; }, In(0, std::numeric_limits<int64_t>::max()),
       "random seed: the same seed gives the same session")
      .Flag("--seed");
  t.Number(
       "fps", [](O & o) -> auto& { return o.fps; }, In(1, 1000), "frame rate")
      .Flag("--fps");
  t.Whole(
      "time_base_den", [](O & o) -> auto& { return o.time_base_den; }, In(1, 1000000),
      "video time base 1/den (iPhone: 1/600, so 240 fps frames alternate 2 and 3 ticks)");
  t.Number(
       "duration_s", [](O & o) -> auto& { return o.duration_s; }, In(0.5, 7200),
       "clip length in seconds (over 60 s only for long recordings: events_per_minute)")
      .Flag("--duration-s");
  t.Whole(
      "width", [](O & o) -> auto& { return o.width; }, In(64, 8192), "frame width (even)");
  t.Whole(
      "height", [](O & o) -> auto& { return o.height; }, In(64, 8192), "frame height (even)");
  t.Pair(
      "range_m", [](O & o) -> auto& { return o.range_min_m; },
      [](O & o) -> auto& { return o.range_max_m; }, In(-1000, 1000),
      "anchor range [min, max] in metres (1.5 <= min < max <= 200)");
  t.List(
      "materials", [](O & o) -> auto& { return o.materials; },
      {{"enum", {"wood", "metal", "foam", "rubber", "plastic", "paper"}}}, 1, 0,
      "materials the objects are drawn from");
  t.Number(
      "camera/focal_px", [](O & o) -> auto& { return o.focal_px; }, In(0, 100000),
      "the phone's focal length (0: 0.8 x width, a 26 mm-equivalent lens)");
  t.Number(
      "camera/max_zoom", [](O & o) -> auto& { return o.max_zoom; }, In(1, 100),
      "the telescope's zoom limit");
  t.Number(
      "camera/target_object_px", [](O & o) -> auto& { return o.target_object_px; }, Above(0, 4096),
      "the zoom keeps the object near this many pixels across");
  t.Number(
      "exposure/exposure_s", [](O & o) -> auto& { return o.exposure_s; }, In(0, 1),
      "exposure time (at most 1/fps)");
  t.Number(
      "exposure/rolling_shutter_readout_s", [](O & o) -> auto& { return o.readout_s; }, In(0, 1),
      "rolling shutter top-to-bottom delay; 0 = global shutter");
  t.Number(
      "exposure/noise_sigma", [](O & o) -> auto& { return o.noise_sigma; }, In(0, 50),
      "sensor noise (sigma, 8-bit levels)");
  t.Whole(
      "encoder/crf", [](O & o) -> auto& { return o.crf; }, In(0, 51), "x264 quality");
  t.OneOf(
      "encoder/preset", [](O & o) -> auto& { return o.preset; },
      {"ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow", "slower",
       "veryslow"},
      "x264 preset");
  AudioKnobs(t);
  SceneKnobs(t);
  return t;
}
}  // namespace

const options::Table<SynthOptions>& SynthOptionTable() {
  static const options::Table<SynthOptions> table = MakeTable();
  return table;
}

void SynthOptions::Check() const {
  CheckOption(!out_dir.empty(), kOptions, "--out is required");
  SynthOptionTable().Check(*this);
  CheckOption(time_base_den >= fps, kOptions,
              "time_base_den must be at least fps (a tick per frame)");
  CheckOption(width % 2 == 0 && height % 2 == 0, kOptions, "size must be even");
  CheckOption(range_min_m >= 1.5 && range_max_m > range_min_m && range_max_m <= 200, kOptions,
              "range must satisfy 1.5 <= min < max <= 200 m");
  for (const std::string& m : materials) MaterialByName(m);
  CheckOption(exposure_s <= 1.0 / fps, kOptions, "exposure_s must lie in [0, 1/fps]");
  CheckOption(readout_s <= 1.0 / fps, kOptions, "readout_s must lie in [0, 1/fps]");
  CheckOption(t_hw_min_s <= t_hw_max_s, kOptions, "t_hw range must be ordered");
  CheckOption(t_hw_min_s + contact_min_frac * duration_s >= 0, kOptions,
              "t_hw may not move the sound before the clip");
  CheckOption(
      contact_min_frac > 0.05 && contact_max_frac < 0.9 && contact_min_frac <= contact_max_frac,
      kOptions, "contact fractions must satisfy 0.05 < min <= max < 0.9");
  CheckOption(
      temperature_min_c >= -40 && temperature_max_c <= 60 && temperature_min_c <= temperature_max_c,
      kOptions, "temperature range must lie in [-40, 60] C");
  CheckOption(jobs >= 0, kOptions, "jobs must be >= 0");
  CheckOption(events_per_minute > 0 || duration_s <= 60, kOptions,
              "clips over 60 s are long recordings: give --events-per-minute");
  CheckOption(events_per_minute <= 0 || duration_s >= 60.0 / events_per_minute + 1.0, kOptions,
              "a long recording must hold at least one throw: duration_s >= 60 / "
              "events_per_minute + 1");
  CheckOption(impacts_map.empty() || !impacts_dir.empty(), kOptions,
              "audio/impacts_map needs audio/impacts (--impacts DIR)");
}

void ApplySynthConfig(const json& cfg, SynthOptions* o) {
  SynthOptionTable().Apply(cfg, o, "synth config");
}

json SynthConfigJson(const SynthOptions& o) { return SynthOptionTable().ToJson(o); }

}  // namespace avd::synth
