// avd-bench-augment: the measurements of scripts/bench-augment.sh (issue "avd-augment",
// acceptance 1, 3 and 4), printed as JSON.
//   check SOURCE AUGMENTED   every pasted event: its light-to-sound delay against its source's,
//                            by the project's onset detector and by a plain cross-correlation of
//                            the pasted audio with the source's; its mask against the moved
//                            source mask (IoU); whole- and sub-sample placements apart
//   read DELTA FULL          reading the same sequences composed from deltas and stored whole
//   pairs PAIRS DATASET      a sample of positives and hard negatives: truth and the onset
//                            detector say whether each window holds an impact onset
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "libavd/augment/augment.h"
#include "libavd/augment/paste.h"
#include "libavd/cli/tool.h"
#include "libavd/core/error.h"
#include "libavd/core/stats.h"
#include "libavd/dataset/h5.h"
#include "libavd/dataset/reader.h"
#include "libavd/pipeline/audio_onset.h"

namespace {
using avd::dataset::EventRecord;
using avd::dataset::SplitReader;
using nlohmann::json;
namespace fs = std::filesystem;

// Lag of `x` against `ref` (samples, parabolic sub-sample), searched in [-max_lag, max_lag].
double BestLag(const std::vector<double>& x, const std::vector<double>& ref, int max_lag) {
  auto corr = [&](int lag) {
    double s = 0;
    for (size_t i = 0; i < ref.size(); ++i) {
      const long j = static_cast<long>(i) + lag;
      if (j >= 0 && j < static_cast<long>(x.size())) s += x[size_t(j)] * ref[i];
    }
    return s;
  };
  int best = 0;
  double bv = corr(0);
  for (int l = -max_lag; l <= max_lag; ++l) {
    const double v = corr(l);
    if (v > bv) {
      bv = v;
      best = l;
    }
  }
  const double a = corr(best - 1), c = corr(best + 1), den = a - 2 * bv + c;
  return best + (den < 0 ? 0.5 * (a - c) / den : 0.0);
}

json Summary(std::vector<double> v) {
  if (v.empty()) return {{"n", 0}};
  for (double& x : v) x = std::abs(x);
  std::sort(v.begin(), v.end());
  return {{"n", v.size()},
          {"median_abs", v[v.size() / 2]},
          {"p90_abs", v[std::min(v.size() - 1, v.size() * 9 / 10)]},
          {"max_abs", v.back()}};
}

struct Checks {
  std::vector<double> onset_err, xcorr_err, truth_err;
  // The detector on the pasted sound alone (mix / scale − base) against the detector on the
  // source's own impact sound as the augmenter cuts it (augment/paste.h), in the source's audio:
  // the same sound on both sides, so what differs is the shift alone.
  std::vector<double> onset_expected_err;
  int onset_outside = 0;  // a pick outside its ±4 ms window: another sound's, not compared
};

// One pasted event of sequence `id` against its source event.
void CheckEvent(const SplitReader& src, const SplitReader& aug, const std::string& id,
                const json& attrs, const EventRecord& e, const std::vector<EventRecord>& evs,
                const json& draw, size_t j, const avd::pipeline::OnsetDetector& det, bool alone,
                Checks* c) {
  const EventRecord& from = evs[j];
  const avd::dataset::SequenceData mix = aug.Read(id, false, false);
  const avd::dataset::SequenceData base = src.Read(attrs["base_sequence"], false, false);
  const avd::dataset::SequenceData orig = src.Read(draw["source"], false, false);
  const double rate = mix.audio_rate;
  c->truth_err.push_back(((e.t_audio_s - e.t_video_s) - (from.t_audio_s - from.t_video_s) -
                          draw["delay_s"][j].get<double>()) *
                         rate);
  // The onset detector on the composed mix and on the source, each near its truth.
  const avd::pipeline::Onset a = det.Detect(mix.audio, mix.audio_rate, mix.audio_t0_s,
                                            e.t_audio_s - 0.004, e.t_audio_s + 0.004);
  const avd::pipeline::Onset b = det.Detect(orig.audio, orig.audio_rate, orig.audio_t0_s,
                                            from.t_audio_s - 0.004, from.t_audio_s + 0.004);
  const bool inside =
      std::abs(a.t_s - e.t_audio_s) <= 0.004 && std::abs(b.t_s - from.t_audio_s) <= 0.004;
  if (a.confidence > 0 && b.confidence > 0 && !inside) ++c->onset_outside;
  if (a.confidence > 0 && b.confidence > 0 && inside) {
    c->onset_err.push_back(
        ((a.t_s - e.t_video_s) - (b.t_s - from.t_video_s) - draw["delay_s"][j].get<double>()) *
        rate);
  }
  // The pasted sound alone (mix / scale − base) against the source's, aligned by truth.
  if (!alone) return;  // another pasted sound rings there: mix − base is not this one alone
  const long n_new = std::lround((e.t_audio_s - mix.audio_t0_s) * rate);
  const long n_src = std::lround((from.t_audio_s - orig.audio_t0_s) * rate);
  const double frac = (e.t_audio_s - mix.audio_t0_s) * rate - static_cast<double>(n_new) -
                      ((from.t_audio_s - orig.audio_t0_s) * rate - static_cast<double>(n_src));
  const double scale = attrs.value("audio_scale", 1.0);
  const double gain = 1.0 / draw.value("range_ratio", 1.0);
  std::vector<double> x, ref;
  for (long k = -40; k < 400; ++k) {
    const long p = n_new + k, q = n_src + k;
    if (p < 0 || q < 0 || p >= long(mix.audio.size()) || q >= long(orig.audio.size())) continue;
    x.push_back(mix.audio[size_t(p)] / scale - base.audio[size_t(p)]);
    ref.push_back(gain * orig.audio[size_t(q)]);
  }
  c->xcorr_err.push_back(BestLag(x, ref, 20) - frac);
  // The onset detector on the mix against the detector on the mix the bench expects: the base's
  // audio plus the source object's sounds as docs/augment.md defines the cut and the move
  // (augment/paste.h CutImpactSound, FractionalDelay for the part of a sample), each moved by its
  // drawn shift and delay (this event's: what truth says). The same noise under the same impact
  // on both sides: what differs is the placement.
  const avd::augment::AugmentOptions ao;  // the bench's runs use the default cut
  auto onset_of = [&](const EventRecord& ev) {
    return std::llround((ev.t_audio_s - orig.audio_t0_s) * rate);
  };
  std::vector<float> scaled(mix.audio.size()), expected(base.audio.begin(), base.audio.end());
  for (size_t k = 0; k < scaled.size(); ++k) scaled[k] = static_cast<float>(mix.audio[k] / scale);
  constexpr int kHalfTaps = 16;
  // Every impact of the source object is pasted (its bounces too): all their cuts.
  for (size_t i = 0; i < evs.size(); ++i) {
    const int64_t limit =
        i + 1 < evs.size() ? onset_of(evs[i + 1]) - std::llround(ao.FadeIn(evs[i + 1].truth) * rate)
                           : static_cast<int64_t>(orig.audio.size());
    const avd::augment::SoundCut cut = avd::augment::CutImpactSound(
        orig.audio, onset_of(evs[i]), limit, int(rate), ao.FadeIn(evs[i].truth), ao.fade_out_s,
        ao.min_sound_s, ao.max_sound_s, ao.decay_ratio);
    const double move_s = i == j
                              ? (e.t_audio_s - from.t_audio_s)
                              : draw["shift_s"][i].get<double>() + draw["delay_s"][i].get<double>();
    const double to0 = (orig.audio_t0_s - mix.audio_t0_s + move_s) * rate + double(cut.first);
    const double whole = std::round(to0);
    const bool exact = std::abs(to0 - whole) < 1e-6;
    const double first = exact ? whole : std::floor(to0);
    const std::vector<float> y =
        exact ? cut.samples : avd::augment::FractionalDelay(cut.samples, to0 - first, kHalfTaps);
    const long at = long(first) - (exact ? 0 : kHalfTaps);
    for (size_t k = 0; k < y.size(); ++k) {
      const long to = at + long(k);
      if (to >= 0 && to < long(expected.size()))
        expected[size_t(to)] += static_cast<float>(gain * y[k]);
    }
  }
  const avd::pipeline::Onset pa =
      det.Detect(scaled, mix.audio_rate, mix.audio_t0_s, e.t_audio_s - 0.004, e.t_audio_s + 0.004);
  const avd::pipeline::Onset pb = det.Detect(expected, mix.audio_rate, mix.audio_t0_s,
                                             e.t_audio_s - 0.004, e.t_audio_s + 0.004);
  if (pa.confidence > 0 && pb.confidence > 0)
    c->onset_expected_err.push_back((pa.t_s - pb.t_s) * rate);
}

double MaskIou(const SplitReader& src, const SplitReader& aug, const EventRecord& e,
               const json& draw, bool* covered) {
  const int shift = draw["shift_frames"];
  const cv::Mat composed = aug.Masks(e.sequence, e.frame_e, e.frame_e).at(e.frame_e);
  const cv::Mat got = composed == e.mask_label;
  const cv::Mat from =
      src.Masks(draw["source"], e.frame_e - shift, e.frame_e - shift).begin()->second > 0;
  const double s = draw["scale"], dx = draw["dx_px"], dy = draw["dy_px"];
  const double cx = draw["center_px"][0], cy = draw["center_px"][1];
  const cv::Mat m = (cv::Mat_<double>(2, 3) << s, 0, cx + dx - s * cx, 0, s, cy + dy - s * cy);
  cv::Mat want;
  cv::warpAffine(from, want, m, from.size(), cv::INTER_LINEAR);
  want = want >= 128;
  *covered = cv::countNonZero((composed > e.mask_label) & want) > 0;
  const double inter = cv::countNonZero(got & want), uni = cv::countNonZero(got | want);
  return uni > 0 ? inter / uni : 1.0;
}

json Check(const fs::path& source, const fs::path& augmented) {
  const avd::pipeline::OnsetDetector det;
  Checks whole, sub;
  std::vector<double> iou_plain, iou_scaled;
  int covered = 0, pasted = 0;
  for (const char* split : {"train", "val", "test"}) {
    const SplitReader src(source, split), aug(augmented, split);
    std::map<std::string, std::vector<EventRecord>> src_events;
    for (const auto& e : src.Events()) src_events[e.sequence].push_back(e);
    for (auto& [k, v] : src_events)
      std::sort(v.begin(), v.end(), [](auto& x, auto& y) { return x.t_audio_s < y.t_audio_s; });
    const std::vector<EventRecord> all = aug.Events();
    for (const EventRecord& e : all) {
      if (e.mask_label < 2) continue;
      bool alone = true;
      for (const EventRecord& o : all) {
        if (o.sequence == e.sequence && o.mask_label >= 2 && o.mask_label != e.mask_label &&
            o.t_audio_s > e.t_audio_s - 0.4 && o.t_audio_s < e.t_audio_s + 0.01)
          alone = false;
      }
      const json attrs = aug.Attrs(e.sequence);
      const json draw =
          json::parse(attrs["paste_draws"].get<std::string>())["pastes"][e.mask_label - 2];
      const auto& evs = src_events.at(draw["source"]);
      size_t j = evs.size();
      for (size_t k = 0; k < evs.size(); ++k) {
        if (evs[k].frame_e + draw["shift_frames"].get<int>() == e.frame_e) j = k;
      }
      if (j == evs.size()) continue;
      ++pasted;
      const double ratio = draw.value("range_ratio", 1.0);
      Checks& c = ratio == 1.0 ? whole : sub;
      CheckEvent(src, aug, e.sequence, attrs, e, evs, draw, j, det, alone, &c);
      bool cov = false;
      const double iou = MaskIou(src, aug, e, draw, &cov);
      if (cov) {
        ++covered;
      } else {
        (draw["scale"].get<double>() == 1.0 ? iou_plain : iou_scaled).push_back(iou);
      }
    }
  }
  auto part = [](const Checks& c) {
    return json{{"truth_delay_err_samples", Summary(c.truth_err)},
                {"onset_detector_err_samples", Summary(c.onset_err)},
                {"onset_detector_outside_window", c.onset_outside},
                {"onset_detector_vs_expected_mix_err_samples", Summary(c.onset_expected_err)},
                {"xcorr_err_samples", Summary(c.xcorr_err)}};
  };
  auto low = [](std::vector<double> v) {
    if (v.empty()) return json{{"n", 0}};
    std::sort(v.begin(), v.end());
    return json{{"n", v.size()}, {"min", v.front()}, {"median", v[v.size() / 2]}};
  };
  return {{"pasted_events", pasted},
          {"whole_sample", part(whole)},
          {"sub_sample", part(sub)},
          {"mask_iou_unscaled", low(iou_plain)},
          {"mask_iou_scaled", low(iou_scaled)},
          {"covered_by_later_objects", covered}};
}

json Read(const fs::path& delta, const fs::path& full, int n) {
  double td = 0, tf = 0;
  int read = 0;
  for (const char* split : {"train", "val", "test"}) {
    const SplitReader d(delta, split), f(full, split);
    for (const std::string& id : f.ids()) {
      if (read >= n) break;
      auto t0 = std::chrono::steady_clock::now();
      const auto a = f.Read(id);
      auto t1 = std::chrono::steady_clock::now();
      const auto b = d.Read(id);
      auto t2 = std::chrono::steady_clock::now();
      if (a.frames_rgb.size() != b.frames_rgb.size()) throw avd::Error("bench", id + ": differs");
      tf += std::chrono::duration<double>(t1 - t0).count();
      td += std::chrono::duration<double>(t2 - t1).count();
      ++read;
    }
  }
  return {{"sequences", read}, {"full_s", tf}, {"delta_s", td}, {"ratio", tf > 0 ? td / tf : 0}};
}

json Pairs(const fs::path& pairs, const fs::path& dataset, int sample) {
  namespace h5 = avd::dataset::h5;
  struct Raw {
    char split[8], sequence[96], audio_sequence[96], kind[10];
    int64_t audio_start;
    int32_t onset_offset;
    uint8_t label;
  };
  h5::Handle t(H5Tcreate(H5T_COMPOUND, sizeof(Raw)));
  const h5::Handle s8 = h5::FixedString(8), s96 = h5::FixedString(96), s10 = h5::FixedString(10);
  H5Tinsert(t.get(), "split", HOFFSET(Raw, split), s8.get());
  H5Tinsert(t.get(), "sequence", HOFFSET(Raw, sequence), s96.get());
  H5Tinsert(t.get(), "audio_sequence", HOFFSET(Raw, audio_sequence), s96.get());
  H5Tinsert(t.get(), "kind", HOFFSET(Raw, kind), s10.get());
  H5Tinsert(t.get(), "audio_start", HOFFSET(Raw, audio_start), H5T_NATIVE_INT64);
  H5Tinsert(t.get(), "onset_offset", HOFFSET(Raw, onset_offset), H5T_NATIVE_INT32);
  H5Tinsert(t.get(), "label", HOFFSET(Raw, label), H5T_NATIVE_UINT8);
  h5::Handle f = h5::OpenFile(pairs / "pairs.h5");
  h5::Handle d = h5::OpenDataset(f.get(), "pairs");
  std::vector<Raw> rows(h5::Dims(d.get())[0]);
  h5::ReadAll(d.get(), t.get(), rows.data());
  std::map<std::string, std::unique_ptr<SplitReader>> rd;
  std::map<std::string, std::vector<EventRecord>> events;
  for (const char* s : {"train", "val", "test"}) {
    rd[s] = std::make_unique<SplitReader>(dataset, s);
    for (const auto& e : rd[s]->Events()) events[e.sequence].push_back(e);
  }
  avd::pipeline::OnsetOptions oo;
  const avd::pipeline::OnsetDetector det(oo);
  std::map<std::string, int> seen, truth_ok, detector_ok;
  // Every k-th row of each kind, so the sample spreads over the whole set.
  std::map<std::string, size_t> of_kind;
  for (const Raw& r : rows) ++of_kind[r.kind];
  std::map<std::string, size_t> idx;
  for (const Raw& r : rows) {
    const std::string kind = r.kind;
    if (kind != "positive" && kind != "hard") continue;
    const size_t step = std::max<size_t>(1, of_kind[kind] / static_cast<size_t>(sample));
    if (idx[kind]++ % step != 0 || seen[kind] >= sample) continue;
    ++seen[kind];
    const SplitReader& r0 = *rd.at(r.split);
    const auto s = r0.Read(r.audio_sequence, false, false);
    const double t0 = s.audio_t0_s + static_cast<double>(r.audio_start) / s.audio_rate;
    const double t1 = t0 + 3200.0 / s.audio_rate;
    bool truth_onset = false;
    for (const auto& e : events[r.audio_sequence]) {
      if (e.t_audio_s >= t0 && e.t_audio_s < t1) truth_onset = true;
    }
    // The detector over the window (with the 60 ms of past it needs before it).
    const avd::pipeline::Onset o = det.Detect(s.audio, s.audio_rate, s.audio_t0_s, t0, t1);
    const bool heard = o.confidence > 0;
    if (truth_onset == (kind == "positive")) ++truth_ok[kind];
    if (heard == (kind == "positive")) ++detector_ok[kind];
  }
  json out = json::object();
  for (const auto& [k, n] : seen)
    out[k] = {{"sampled", n}, {"truth_agrees", truth_ok[k]}, {"detector_agrees", detector_ok[k]}};
  return out;
}
}  // namespace

int main(int argc, char** argv) {
  std::string a, b, mode;
  int n = 50;
  return avd::cli::RunTool(
      "avd-bench-augment", "Measurements of avd-augment (scripts/bench-augment.sh)", argc, argv,
      [&](CLI::App& app) {
        app.add_option("mode", mode, "check | read | pairs")
            ->required()
            ->check(CLI::IsMember({"check", "read", "pairs"}));
        app.add_option("a", a, "check: source dataset; read: delta dataset; pairs: pairs folder")
            ->required();
        app.add_option("b", b, "check: augmented dataset; read: full dataset; pairs: dataset")
            ->required();
        app.add_option("--n", n, "read: sequences; pairs: sample per kind")
            ->check(CLI::Range(1, 1000000));
      },
      [&] {
        json out;
        if (mode == "check") out = Check(a, b);
        if (mode == "read") out = Read(a, b, n);
        if (mode == "pairs") out = Pairs(a, b, n);
        std::cout << out.dump() << "\n";
        return 0;
      });
}
