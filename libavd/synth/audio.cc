#include "libavd/synth/audio.h"

#include <algorithm>
#include <cmath>
#include <complex>
#include <functional>
#include <numbers>
#include <numeric>
#include <optional>

#include "libavd/core/filters.h"
#include "libavd/core/stats.h"
#include "libavd/synth/rng.h"

namespace avd::synth {
namespace {
using cd = std::complex<double>;

// Cut-off of the air-absorption low-pass at range r: ~16 kHz at 2 m, ~3.4 kHz at 65 m.
double AirCutoffHz(double range_m) { return 18000.0 / (1.0 + range_m / 15.0); }

void OnePoleLowpass(std::vector<double>* x, double cutoff_hz, int rate_hz) {
  const double a = std::exp(-2 * kPi * cutoff_hz / rate_hz);
  double y = 0;
  for (double& v : *x) {
    y = a * y + (1 - a) * v;
    v = y;
  }
}

// Response of mode (freq, decay) to the force sin(π s / tc) on [0, tc], at τ >= 0 after the
// contact began: ∫ F(s) e^(−α(τ−s)) sin(ω(τ−s)) ds in closed form.
class ModeResponse {
 public:
  ModeResponse(double freq_hz, double decay_s, double tc_s)
      : lambda_(-1.0 / decay_s, 2 * kPi * freq_hz), beta_(kPi / tc_s), tc_(tc_s) {}
  double At(double tau) const {
    if (tau <= 0) return 0.0;
    const double t = std::min(tau, tc_);
    const cd ib(0, beta_);
    const cd m1 = ib - std::conj(lambda_);
    const cd m2 = ib - lambda_;
    const cd term1 = std::exp(std::conj(lambda_) * tau) * (std::exp(m1 * t) - 1.0) / m1;
    const cd term2 = std::exp(lambda_ * tau) * (std::exp(m2 * t) - 1.0) / m2;
    return 0.5 * (term1 - term2).real();
  }

 private:
  cd lambda_;
  double beta_, tc_;
};

// Pink-ish background noise (Paul Kellet's filter) and gusty low-frequency wind, a sample at a
// time (a long recording's blocks draw the same sequence as one whole track).
class AmbientGen {
 public:
  AmbientGen(int rate_hz, Rng* rng)
      : rate_hz_(rate_hz), rng_(rng), wind_a_(std::exp(-2 * kPi * 120.0 / rate_hz)) {}
  void Next(double* pink, double* wind) {
    const double w = rng_->Normal();
    b0_ = 0.99765 * b0_ + w * 0.0990460;
    b1_ = 0.96300 * b1_ + w * 0.2965164;
    b2_ = 0.57000 * b2_ + w * 1.0526913;
    *pink = b0_ + b1_ + b2_ + w * 0.1848;
    brown_ = 0.998 * brown_ + 0.05 * rng_->Normal();
    if (i_ % static_cast<size_t>(rate_hz_ / 4) == 0) gust_target_ = rng_->Uniform(0.2, 1.0);
    gust_ += (gust_target_ - gust_) * 2e-5;
    wind_lp_ = wind_a_ * wind_lp_ + (1 - wind_a_) * brown_;
    *wind = wind_lp_ * gust_;
    ++i_;
  }

 private:
  int rate_hz_;
  Rng* rng_;
  double wind_a_;
  double b0_ = 0, b1_ = 0, b2_ = 0, brown_ = 0, wind_lp_ = 0;
  double gust_ = 0.5, gust_target_ = 0.5;
  size_t i_ = 0;
};

// The gains that give the noise its RMS `rms`, wind_share of its power in the wind: from the
// pink and wind generators' own RMS over the track (0 for a silent one).
struct NoiseGains {
  double pink = 0, wind = 0;
};
NoiseGains GainsFor(double pink_rms, double wind_rms, double rms, double wind_share) {
  return {pink_rms > 0 ? rms * std::sqrt(1 - wind_share) / pink_rms : 0,
          wind_rms > 0 ? rms * std::sqrt(wind_share) / wind_rms : 0};
}

std::vector<double> AmbientNoise(size_t n, int rate_hz, double rms, double wind_share, Rng* rng) {
  std::vector<double> pink(n), wind(n);
  AmbientGen gen(rate_hz, rng);
  for (size_t i = 0; i < n; ++i) gen.Next(&pink[i], &wind[i]);
  auto rms_of = [](const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x * x;
    return std::sqrt(s / std::max<size_t>(1, v.size()));
  };
  const NoiseGains g = GainsFor(rms_of(pink), rms_of(wind), rms, wind_share);
  std::vector<double> out(n);
  for (size_t i = 0; i < n; ++i) out[i] = pink[i] * g.pink + wind[i] * g.wind;
  return out;
}

// A small Schroeder reverberator (four combs, two all-passes): a late tail for indoor-ish clips.
// It runs a block at a time: each comb keeps the outputs and each all-pass the inputs and
// outputs its delay reaches back to, so a long recording's track in blocks gets the tail the
// whole track would (the same arithmetic, sample for sample).
class Reverberator {
 public:
  Reverberator(int rate_hz, double rt60_s) {
    for (const double ms : {29.7, 37.1, 41.1, 43.7}) {
      combs_.push_back(Line(static_cast<size_t>(ms * 1e-3 * rate_hz)));
      comb_g_.push_back(std::pow(10.0, -3.0 * ms * 1e-3 / rt60_s));
    }
    for (const double ms : {5.0, 1.7}) {
      const auto delay = static_cast<size_t>(ms * 1e-3 * rate_hz);
      passes_.push_back({Line(delay), Line(delay)});
    }
  }
  // The wet signal of the next block of dry samples.
  std::vector<double> Process(const std::vector<double>& dry) {
    std::vector<double> wet(dry.size(), 0.0);
    for (size_t k = 0; k < combs_.size(); ++k) {
      for (size_t i = 0; i < dry.size(); ++i) {
        const double y = dry[i] + comb_g_[k] * combs_[k].Delayed();
        combs_[k].Push(y);
        wet[i] += 0.25 * y;
      }
    }
    constexpr double kG = 0.7;
    for (Pass& p : passes_) {
      for (double& w : wet) {
        const double x = w;
        w = -kG * x + p.in.Delayed() + kG * p.out.Delayed();
        p.in.Push(x);
        p.out.Push(w);
      }
    }
    return wet;
  }

 private:
  // The last `delay` values (zeros before the first), the oldest first out.
  struct Line {
    explicit Line(size_t delay) : v(delay, 0.0) {}
    double Delayed() const { return v.empty() ? 0.0 : v[at]; }
    void Push(double x) {
      if (v.empty()) return;
      v[at] = x;
      at = (at + 1) % v.size();
    }
    std::vector<double> v;
    size_t at = 0;
  };
  struct Pass {
    Line in, out;
  };
  std::vector<Line> combs_;
  std::vector<double> comb_g_;
  std::vector<Pass> passes_;
};

std::vector<double> Reverb(const std::vector<double>& dry, int rate_hz, double rt60_s) {
  return Reverberator(rate_hz, rt60_s).Process(dry);
}
}  // namespace

double ImpactPeak(const ImpactParams& p) {
  const double size_gain = std::sqrt(std::max(p.size_m, 0.02) / 0.1);
  return p.material->loudness * std::pow(p.impact_speed_m_s / 3.0, 1.2) * size_gain /
         std::max(p.range_m, 0.1);
}

namespace {
// The last steps of every impact: air absorption, the level it has at its range (ImpactPeak), and
// the sum into `out` from sample i0 (y[0] is out[i0]; what falls outside out is dropped).
double Place(const ImpactParams& p, int rate_hz, int64_t i0, std::vector<double> y,
             std::vector<float>* out) {
  if (p.air_absorption) OnePoleLowpass(&y, AirCutoffHz(p.range_m), rate_hz);
  double peak = 0;
  for (double v : y) peak = std::max(peak, std::abs(v));
  if (peak <= 0) return 0.0;
  const double gain = ImpactPeak(p) / peak;
  const int64_t begin = std::max<int64_t>(i0, 0);
  const int64_t end =
      std::min<int64_t>(i0 + static_cast<int64_t>(y.size()), static_cast<int64_t>(out->size()));
  for (int64_t i = begin; i < end; ++i) {
    (*out)[static_cast<size_t>(i)] += static_cast<float>(gain * y[static_cast<size_t>(i - i0)]);
  }
  return ImpactPeak(p);
}

// A recording, its onset sample at the arrival time (sub-sample exact, band-limited), from a
// little before its first sample (the resampling kernel's reach) to its end.
double AddRecordedImpact(const ImpactParams& p, int rate_hz, double t0_s, std::vector<float>* out) {
  const RecordedImpact& r = *p.recording;
  constexpr int64_t kLeadSamples = 64;  // over the kernel's half-width at any rate ratio here
  const double t_start = p.t_arrival_s - r.onset_s;
  const int64_t i0 = static_cast<int64_t>(std::floor((t_start - t0_s) * rate_hz)) - kLeadSamples;
  const auto len =
      static_cast<int64_t>(std::ceil(static_cast<double>(r.samples.size()) / r.rate_hz * rate_hz)) +
      2 * kLeadSamples;
  const int64_t n = static_cast<int64_t>(out->size());
  if (i0 >= n || i0 + len <= 0) return 0.0;
  std::vector<double> y(static_cast<size_t>(len), 0.0);
  AddRecording(r, 1.0, p.t_arrival_s, rate_hz, t0_s + static_cast<double>(i0) / rate_hz, &y);
  return Place(p, rate_hz, i0, std::move(y), out);
}
}  // namespace

double AddImpact(const ImpactParams& p, int rate_hz, double t0_s, std::vector<float>* out) {
  if (p.recording) return AddRecordedImpact(p, rate_hz, t0_s, out);
  const MaterialSpec& m = *p.material;
  const double freq_scale = 0.1 / std::max(p.size_m, 0.02);
  double longest = 0;
  std::vector<ModeResponse> modes;
  std::vector<double> amps;
  for (const Mode& mode : m.modes) {
    const double f = std::min(mode.freq_hz * freq_scale, 0.45 * rate_hz);
    modes.emplace_back(f, mode.decay_s, m.contact_s);
    // The pulse itself filters the modes: a soft (long) contact excites high ones less.
    amps.push_back(mode.amp);
    longest = std::max(longest, mode.decay_s);
  }
  // The first sample at or after the arrival: nothing before it, exactly.
  const double first = (p.t_arrival_s - t0_s) * rate_hz;
  const auto i0 = static_cast<int64_t>(std::ceil(first - 1e-9));
  const auto len = static_cast<int64_t>(std::ceil((7.0 * longest + m.contact_s) * rate_hz)) + 1;
  const int64_t begin = std::max<int64_t>(i0, 0);
  const int64_t end = std::min<int64_t>(i0 + len, static_cast<int64_t>(out->size()));
  if (end <= begin) return 0.0;
  // The ringing modes and the contact's click, each scaled to its share of the peak: a hard
  // contact is short, so its modes' raw response is small, but what rings is what one hears.
  std::vector<double> modal(static_cast<size_t>(end - i0), 0.0), click(modal.size(), 0.0);
  Rng rng(p.seed);
  for (size_t k = 0; k < modal.size(); ++k) {
    const double tau =
        (static_cast<double>(i0 + static_cast<int64_t>(k)) / rate_hz + t0_s) - p.t_arrival_s;
    double v = 0;
    for (size_t j = 0; j < modes.size(); ++j) v += amps[j] * modes[j].At(tau);
    modal[k] = v;
    // The contact's own click: broadband noise under the force pulse.
    if (tau >= 0 && tau < m.contact_s) click[k] = std::sin(kPi * tau / m.contact_s) * rng.Normal();
  }
  auto peak_of = [](const std::vector<double>& v) {
    double pk = 0;
    for (double x : v) pk = std::max(pk, std::abs(x));
    return pk;
  };
  const double pm = peak_of(modal), pc = peak_of(click);
  // The realism option: a slower attack, rising over attack_contacts contact durations.
  const double rise_s = p.attack_contacts * m.contact_s;
  std::vector<double> y(modal.size(), 0.0);
  for (size_t k = 0; k < y.size(); ++k) {
    y[k] =
        (pm > 0 ? (1.0 - m.click) * modal[k] / pm : 0.0) + (pc > 0 ? m.click * click[k] / pc : 0.0);
    const double tau =
        (static_cast<double>(i0 + static_cast<int64_t>(k)) / rate_hz + t0_s) - p.t_arrival_s;
    if (rise_s > 0 && tau < rise_s) y[k] *= 0.5 - 0.5 * std::cos(kPi * std::max(tau, 0.0) / rise_s);
  }
  return Place(p, rate_hz, i0, std::move(y), out);
}

namespace {
// Spans of the band SNR: the detector's background before an onset, the sound's peak after it,
// and the filter's settling lead.
constexpr double kBandBackgroundS = 0.06;
constexpr double kBandPeakS = 0.05;
constexpr double kBandLeadS = 0.02;

constexpr double kAudibleWindowS = 0.0005;  // the level an onset detector can see (0.5 ms)

struct BandAudibility {
  double snr_db = std::numeric_limits<double>::quiet_NaN();
  double audible_lag_s = std::numeric_limits<double>::quiet_NaN();
};

// The first kAudibleWindowS window from the onset (`at`) on whose RMS reaches `rms`: how long
// the sound takes to stand as loud as its background in the band, in samples from `at` (-1:
// never). A modal hit is there in its first window; a recorded knock's lead-in can sit under
// the noise for milliseconds, and no detector that listens for sound can time what is not yet
// over the noise (the 2 % onset truth lies 34 dB under the peak).
int64_t FirstAsLoudAs(const std::vector<double>& own_hp, int64_t at, double rms, int rate) {
  const auto w = std::max<int64_t>(1, static_cast<int64_t>(std::lround(kAudibleWindowS * rate)));
  const auto n = static_cast<int64_t>(own_hp.size());
  const double bar = rms * rms * static_cast<double>(w);
  double sum = 0;
  for (int64_t i = at; i < n; ++i) {
    sum += own_hp[static_cast<size_t>(i)] * own_hp[static_cast<size_t>(i)];
    if (i - at >= w) sum -= own_hp[static_cast<size_t>(i - w)] * own_hp[static_cast<size_t>(i - w)];
    if (i - at + 1 >= w && sum >= bar) return i + 1 - w - at;
  }
  return -1;
}

// An event's own sound (`ip`, rendered alone) high-passed at band_hz, its peak over the RMS of
// the rest of the track (`out` less the event) in the same band before it: how far it stands
// out of what a detector listening in that band hears (paper §IV-D: the onset is found against
// the background just before it, which holds other impacts' rings as well as the noise); and
// how long after its onset truth it first reaches that RMS (FirstAsLoudAs).
// `out` holds the track from sample out_start on.
BandAudibility MeasureInBand(const ImpactParams& ip, const std::vector<float>& out,
                             int64_t out_start, int rate, double band_hz) {
  BandAudibility r;
  const auto n = out_start + static_cast<int64_t>(out.size());
  const auto onset = static_cast<int64_t>(std::ceil(ip.t_arrival_s * rate));
  const int64_t b = std::max<int64_t>(
      out_start, onset - static_cast<int64_t>((kBandBackgroundS + kBandLeadS) * rate));
  const int64_t e = std::min<int64_t>(n, onset + static_cast<int64_t>(kBandPeakS * rate));
  if (onset <= b || onset >= e) return r;
  std::vector<float> own(static_cast<size_t>(e - b), 0.0f);
  AddImpact(ip, rate, static_cast<double>(b) / rate, &own);
  std::vector<float> rest(own.size());
  for (size_t i = 0; i < own.size(); ++i)
    rest[i] = out[static_cast<size_t>(b - out_start) + i] - own[i];
  const std::vector<double> own_hp = HighPass(own, rate, band_hz);
  const std::vector<double> rest_hp = HighPass(rest, rate, band_hz);
  // The background: the 60 ms before the onset, past the filter's settling lead.
  const int64_t at = onset - b;  // the onset within the span
  const int64_t bg_from = std::max(std::min(at, static_cast<int64_t>(kBandLeadS * rate)),
                                   at - static_cast<int64_t>(kBandBackgroundS * rate));
  double peak = 0, sum = 0;
  for (int64_t i = at; i < e - b; ++i)
    peak = std::max(peak, std::abs(own_hp[static_cast<size_t>(i)]));
  for (int64_t i = bg_from; i < at; ++i)
    sum += rest_hp[static_cast<size_t>(i)] * rest_hp[static_cast<size_t>(i)];
  const double rms = std::sqrt(sum / static_cast<double>(std::max<int64_t>(1, at - bg_from)));
  r.snr_db = peak <= 0 ? -120.0 : rms <= 0 ? 120.0 : 20 * std::log10(peak / rms);
  const int64_t lag = FirstAsLoudAs(own_hp, at, rms, rate);
  if (lag >= 0)  // from the truth (t_arrival_s, between samples) to the window's first sample
    r.audible_lag_s = std::max(0.0, static_cast<double>(b + at + lag) / rate - ip.t_arrival_s);
  return r;
}
}  // namespace

namespace {
// Every sound of a clip's track with its random draws made, in the order RenderClipAudio has
// always drawn them (each event's contact noise, then each distractor's).
struct TrackSounds {
  std::vector<ImpactParams> events;  // per ClipPlan::events
  struct Distractor {
    bool clap = false;
    ImpactParams knock;
    int64_t i0 = 0;             // a clap's first sample
    std::vector<double> burst;  // a clap's samples
    double burst_peak = 0;
    double level = 0;
  };
  std::vector<Distractor> distractors;
};

TrackSounds PlanSounds(ClipPlan* clip, const ClipAudioOptions& options) {
  TrackSounds ts;
  Rng rng(clip->audio_seed);
  for (EventTruth& e : clip->events) {
    ImpactParams ip;
    ip.material = &clip->MaterialOf(e);
    ip.size_m = CharacteristicSize(clip->ObjectOf(e));
    ip.impact_speed_m_s = e.impact_speed_m_s;
    ip.range_m = e.range_m;
    ip.t_arrival_s = e.t_sound_s;
    ip.air_absorption = options.air_absorption;
    ip.seed = e.sound_seed = rng.Next() >> 11;  // 53 bits: exact in any JSON reader
    ip.attack_contacts = options.modal_attack_contacts;
    if (e.recording >= 0 && options.impacts != nullptr)
      ip.recording = &options.impacts->recordings()[static_cast<size_t>(e.recording)];
    ts.events.push_back(ip);
  }
  if (!options.distractors) return ts;
  for (const SoundDistractor& d : clip->sounds) {
    TrackSounds::Distractor x;
    x.level = d.level;
    if (d.kind == "knock") {
      ImpactParams& ip = x.knock;
      ip.material = &MaterialByName(d.material);
      ip.size_m = 0.08;
      ip.range_m = 1.0;
      ip.t_arrival_s = d.t_s;
      ip.seed = rng.Next();
      ip.impact_speed_m_s = 3.0 * std::pow(d.level / ImpactPeak(ip), 1 / 1.2);
    } else {
      // A clap: a short burst of band-limited noise.
      x.clap = true;
      Rng crng(rng.Next());
      x.i0 = static_cast<int64_t>(std::ceil(d.t_s * options.rate_hz));
      x.burst.resize(static_cast<size_t>(0.03 * options.rate_hz));
      for (size_t k = 0; k < x.burst.size(); ++k)
        x.burst[k] = crng.Normal() * std::exp(-static_cast<double>(k) / (0.004 * options.rate_hz));
      OnePoleLowpass(&x.burst, 5000.0, options.rate_hz);
      for (double v : x.burst) x.burst_peak = std::max(x.burst_peak, std::abs(v));
    }
    ts.distractors.push_back(std::move(x));
  }
  return ts;
}

// A clap into `out` (which holds the track from sample out_start).
void AddClap(const TrackSounds::Distractor& d, int64_t out_start, std::vector<float>* out) {
  const auto n = static_cast<int64_t>(out->size());
  for (int64_t k = std::max<int64_t>(0, out_start - d.i0);
       k < static_cast<int64_t>(d.burst.size()) && d.i0 + k - out_start < n; ++k) {
    (*out)[static_cast<size_t>(d.i0 + k - out_start)] += static_cast<float>(
        d.level * d.burst[static_cast<size_t>(k)] / std::max(d.burst_peak, 1e-12));
  }
}
}  // namespace

std::vector<float> RenderClipAudio(ClipPlan* clip, const ClipAudioOptions& options) {
  const auto n = static_cast<size_t>(std::llround(clip->duration_s * options.rate_hz));
  std::vector<float> sound(n, 0.0f);
  const TrackSounds ts = PlanSounds(clip, options);
  const std::vector<ImpactParams>& own = ts.events;  // each event's sound, for its band SNR
  for (size_t k = 0; k < clip->events.size(); ++k)
    clip->events[k].peak_level = AddImpact(own[k], options.rate_hz, 0.0, &sound);
  for (const TrackSounds::Distractor& d : ts.distractors) {
    if (d.clap)
      AddClap(d, 0, &sound);
    else
      AddImpact(d.knock, options.rate_hz, 0.0, &sound);
  }
  std::vector<double> mix(sound.begin(), sound.end());
  if (options.reverb && clip->reverb) {
    const std::vector<double> wet = Reverb(mix, options.rate_hz, clip->reverb_rt60_s);
    for (size_t i = 0; i < n; ++i) mix[i] += 0.25 * wet[i];
  }
  if (options.noise && clip->noise_rms > 0) {
    Rng nrng(clip->audio_seed ^ 0xA5A5A5A5ULL);
    const std::vector<double> amb =
        AmbientNoise(n, options.rate_hz, clip->noise_rms, clip->wind_share, &nrng);
    for (size_t i = 0; i < n; ++i) mix[i] += amb[i];
  }
  std::vector<float> out(n);
  for (size_t i = 0; i < n; ++i) out[i] = static_cast<float>(std::clamp(mix[i], -1.0, 1.0));
  if (options.band_hz > 0) {
    for (size_t k = 0; k < clip->events.size(); ++k) {
      if (clip->events[k].peak_level <= 0) continue;
      const BandAudibility a = MeasureInBand(own[k], out, 0, options.rate_hz, options.band_hz);
      clip->events[k].band_snr_db = a.snr_db;
      clip->events[k].band_audible_lag_s = a.audible_lag_s;
    }
  }
  return out;
}

namespace {
// A sound rendered whole into its own span of the track (from sample `start`), then mixed into
// each block it overlaps: a block's edge never cuts what the renderer normalises.
struct Voice {
  int64_t start = 0;
  std::vector<float> samples;
  int64_t end() const { return start + static_cast<int64_t>(samples.size()); }
};
// How far a sound reaches before and after its arrival: a recording's lead-in and the rest of
// the file (with room for the resampling kernel), a modal sound's 7 decay times of its longest
// mode and the contact.
void VoiceReach(const ImpactParams& p, double* before_s, double* after_s) {
  constexpr double kMarginS = 0.01;
  if (p.recording != nullptr) {
    const RecordedImpact& r = *p.recording;
    *before_s = r.onset_s + kMarginS;
    *after_s = static_cast<double>(r.samples.size()) / r.rate_hz - r.onset_s + kMarginS;
    return;
  }
  double longest = 0;
  for (const Mode& m : p.material->modes) longest = std::max(longest, m.decay_s);
  *before_s = kMarginS;
  *after_s = 7.0 * longest + p.material->contact_s + kMarginS;
}

Voice RenderVoice(const ImpactParams& p, int rate, double* peak) {
  double before_s = 0, after_s = 0;
  VoiceReach(p, &before_s, &after_s);
  Voice v;
  v.start = static_cast<int64_t>(std::floor((p.t_arrival_s - before_s) * rate));
  v.samples.assign(static_cast<size_t>(std::ceil((before_s + after_s) * rate)), 0.0f);
  const double pk = AddImpact(p, rate, static_cast<double>(v.start) / rate, &v.samples);
  if (peak != nullptr) *peak = pk;
  return v;
}

void MixVoice(const Voice& v, int64_t b0, std::vector<float>* block) {
  const auto b1 = b0 + static_cast<int64_t>(block->size());
  for (int64_t i = std::max(v.start, b0); i < std::min(v.end(), b1); ++i)
    (*block)[static_cast<size_t>(i - b0)] += v.samples[static_cast<size_t>(i - v.start)];
}
}  // namespace

void RenderClipAudioBlocks(ClipPlan* clip, const ClipAudioOptions& options, double block_s,
                           const std::function<void(const std::vector<float>&)>& sink) {
  const int rate = options.rate_hz;
  // The longest lead-in of any sound of the track (a recording's onset into its file).
  double max_lead_s = 0.01;
  if (options.impacts != nullptr) {
    for (const RecordedImpact& r : options.impacts->recordings())
      max_lead_s = std::max(max_lead_s, r.onset_s + 0.01);
  }
  const auto n = static_cast<int64_t>(std::llround(clip->duration_s * rate));
  const TrackSounds ts = PlanSounds(clip, options);
  // The sounds in time order, each rendered when the blocks reach it and dropped after.
  std::vector<std::pair<double, int>> order;  // (arrival, index: events, then ~distractor)
  for (size_t k = 0; k < ts.events.size(); ++k)
    order.emplace_back(ts.events[k].t_arrival_s, static_cast<int>(k));
  for (size_t k = 0; k < ts.distractors.size(); ++k) {
    if (!ts.distractors[k].clap)
      order.emplace_back(ts.distractors[k].knock.t_arrival_s, ~static_cast<int>(k));
  }
  std::sort(order.begin(), order.end());
  // The noise's level is set by its RMS over the whole track: a first pass draws it all.
  const bool noise = options.noise && clip->noise_rms > 0;
  double pink_gain = 0, wind_gain = 0;
  if (noise) {
    Rng nrng(clip->audio_seed ^ 0xA5A5A5A5ULL);
    AmbientGen gen(rate, &nrng);
    double sp = 0, sw = 0, p = 0, w = 0;
    for (int64_t i = 0; i < n; ++i) {
      gen.Next(&p, &w);
      sp += p * p;
      sw += w * w;
    }
    const NoiseGains g =
        GainsFor(std::sqrt(sp / std::max<int64_t>(1, n)), std::sqrt(sw / std::max<int64_t>(1, n)),
                 clip->noise_rms, clip->wind_share);
    pink_gain = g.pink;
    wind_gain = g.wind;
  }
  Rng nrng(clip->audio_seed ^ 0xA5A5A5A5ULL);
  AmbientGen gen(rate, &nrng);
  std::optional<Reverberator> reverb;
  if (options.reverb && clip->reverb) reverb.emplace(rate, clip->reverb_rt60_s);
  const auto block = std::max<int64_t>(1, static_cast<int64_t>(block_s * rate));
  const auto keep = static_cast<int64_t>(0.25 * rate);  // of the track, for the band SNR
  std::vector<Voice> voices;
  size_t next = 0, measured = 0;
  std::vector<size_t> by_sound(clip->events.size());  // the events by their sound's time
  std::iota(by_sound.begin(), by_sound.end(), size_t{0});
  std::stable_sort(by_sound.begin(), by_sound.end(), [&](size_t a, size_t b) {
    return clip->events[a].t_sound_s < clip->events[b].t_sound_s;
  });
  std::vector<float> recent;  // the track from sample recent_start on
  int64_t recent_start = 0;
  for (int64_t b0 = 0; b0 < n; b0 += block) {
    const int64_t b1 = std::min(n, b0 + block);
    // Started before their first sample: no sound reaches more than a few seconds before its
    // arrival (a recording's lead-in), so the order by arrival is an order by start within that.
    for (; next < order.size() && order[next].first - max_lead_s < static_cast<double>(b1) / rate;
         ++next) {
      const int k = order[next].second;
      if (k >= 0) {
        voices.push_back(RenderVoice(ts.events[static_cast<size_t>(k)], rate,
                                     &clip->events[static_cast<size_t>(k)].peak_level));
      } else {
        const int d = ~k;  // a distractor's index
        voices.push_back(RenderVoice(ts.distractors[static_cast<size_t>(d)].knock, rate, nullptr));
      }
    }
    std::erase_if(voices, [&](const Voice& v) { return v.end() <= b0; });
    std::vector<float> sound(static_cast<size_t>(b1 - b0), 0.0f);
    for (const Voice& v : voices) MixVoice(v, b0, &sound);
    for (const TrackSounds::Distractor& d : ts.distractors) {
      if (d.clap) AddClap(d, b0, &sound);
    }
    std::vector<double> wet;
    if (reverb) wet = reverb->Process(std::vector<double>(sound.begin(), sound.end()));
    std::vector<float> out(sound.size());
    for (size_t i = 0; i < sound.size(); ++i) {
      double mix = sound[i];
      if (reverb) mix += 0.25 * wet[i];
      if (noise) {
        double p = 0, w = 0;
        gen.Next(&p, &w);
        mix += p * pink_gain + w * wind_gain;
      }
      out[i] = static_cast<float>(std::clamp(mix, -1.0, 1.0));
    }
    sink(out);
    if (options.band_hz <= 0) continue;
    // Each event's band SNR once the track holds its span (80 ms before, 50 ms after).
    recent.insert(recent.end(), out.begin(), out.end());
    for (; measured < by_sound.size(); ++measured) {
      const size_t k = by_sound[measured];
      EventTruth& e = clip->events[k];
      if (e.t_sound_s + 0.06 > static_cast<double>(b1) / rate && b1 < n) break;
      if (e.peak_level <= 0) continue;
      const BandAudibility a =
          MeasureInBand(ts.events[k], recent, recent_start, rate, options.band_hz);
      e.band_snr_db = a.snr_db;
      e.band_audible_lag_s = a.audible_lag_s;
    }
    const auto drop = std::max<int64_t>(0, static_cast<int64_t>(recent.size()) - keep);
    recent.erase(recent.begin(), recent.begin() + drop);
    recent_start += drop;
  }
}

}  // namespace avd::synth
