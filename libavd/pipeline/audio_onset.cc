#include "libavd/pipeline/audio_onset.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <numbers>
#include <optional>

#include "libavd/core/error.h"
#include "libavd/core/stats.h"

namespace avd::pipeline {
namespace {
constexpr const char* kComponent = "pipeline.onset";

// Tuning constants of the windowed detection (DetectWith), named once with their reasons.
// Audio read beyond each end of the window: the filters settle before it opens, and the AIC and
// ring tests can look past its close.
constexpr double kContextPadS = 0.02;
// The background ends this long before the level it is compared with: an onset's own rise
// (a few ms of attack) is not its background.
constexpr double kBackgroundGapS = 0.003;
// Fewer samples than this in the window, or before it, leave nothing to measure.
constexpr int64_t kMinSpanSamples = 32;
// The long energy scale is this many short windows, with a bar this much lower: more of a weak
// impact's energy against steadier noise.
constexpr int kLongScaleWindows = 3;
constexpr double kLongScaleBarDropDb = 2.0;
// Where an excursion's peak is looked for: the ring test (an impact's modes build up within a
// few ms) and the transient after the first jump (AAC's pre-echo leads it by up to ~8 ms).
constexpr double kRingPeakSearchS = 0.006;
constexpr double kTransientSearchS = 0.008;
// The AIC split needs this many samples around the pick to compare two variances.
constexpr int64_t kMinAicSpan = 16;
// Pre-echo re-splits (each moves the pick towards the transient); two reach it in practice.
constexpr int kPreEchoPasses = 2;
// Confidence from the best margin over the bar: 3 dB under the plain bar is 0, 21 dB over it 1.
constexpr double kConfidenceFloorDb = 3.0;
constexpr double kConfidenceSpanDb = 24.0;

// AIC picker (Maeda 1985) over z[lo, lo + m): the split into two stationary parts with the least
// total log-variance.
class Aic {
 public:
  Aic(const std::vector<double>& z, int64_t lo, int64_t m)
      : c1_(static_cast<size_t>(m + 1), 0.0), c2_(c1_) {
    for (int64_t i = 0; i < m; ++i) {
      const double v = z[static_cast<size_t>(lo + i)];
      c1_[static_cast<size_t>(i + 1)] = c1_[static_cast<size_t>(i)] + v;
      c2_[static_cast<size_t>(i + 1)] = c2_[static_cast<size_t>(i)] + v * v;
    }
  }
  double Var(int64_t a, int64_t b) const {  // [a, b)
    const double cnt = static_cast<double>(b - a);
    const double s1 = c1_[static_cast<size_t>(b)] - c1_[static_cast<size_t>(a)];
    const double s2 = c2_[static_cast<size_t>(b)] - c2_[static_cast<size_t>(a)];
    return std::max(s2 / cnt - (s1 / cnt) * (s1 / cnt), 1e-30);
  }
  int64_t Split(int64_t a, int64_t b) const {  // inside [a, b); -1 when too short
    double best = std::numeric_limits<double>::infinity();
    int64_t pick = -1;
    for (int64_t k = a + 4; k < b - 4; ++k) {
      const double aic = static_cast<double>(k - a) * std::log(Var(a, k)) +
                         static_cast<double>(b - k) * std::log(Var(k, b));
      if (aic < best) {
        best = aic;
        pick = k;
      }
    }
    return b - a > 12 ? pick : -1;
  }

 private:
  std::vector<double> c1_, c2_;
};

// The levels of half-overlapping windows `win` long over the background span before `at`: from
// `at - gap - pre` (at least 0) up to `at - gap`, so that an onset's own rise is not its
// background.
template <class Level>
void PastLevels(const Level& level, int64_t at, int64_t gap, int64_t pre, int win,
                std::vector<double>* out) {
  out->clear();
  for (int64_t k = std::max<int64_t>(0, at - gap - pre); k + win <= at - gap;
       k += std::max(1, win / 2))
    out->push_back(level(k));
}

// Mean energy per hop and the background level before each hop (median of the preceding span,
// skipping the last few milliseconds so an onset's own rise is not its background).
struct Energy {
  std::vector<double> e, bg;
  int hop = 1, win = 1;
};

Energy Frames(const std::vector<double>& y, int rate, const OnsetOptions& o, size_t begin,
              size_t end) {
  Energy out;
  out.hop = std::max(1, static_cast<int>(std::lround(o.hop_ms * 1e-3 * rate)));
  out.win = std::max(out.hop, static_cast<int>(std::lround(o.window_ms * 1e-3 * rate)));
  for (size_t i = begin; i + static_cast<size_t>(out.win) <= end;
       i += static_cast<size_t>(out.hop)) {
    double s = 0;
    for (int k = 0; k < out.win; ++k)
      s += y[i + static_cast<size_t>(k)] * y[i + static_cast<size_t>(k)];
    out.e.push_back(s / out.win + 1e-20);
  }
  const int span = std::max(1, static_cast<int>(o.background_ms / o.hop_ms));
  const int gap = std::max(1, static_cast<int>(4.0 / o.hop_ms));
  out.bg.resize(out.e.size(), 1e-20);
  std::vector<double> buf;
  for (size_t k = 0; k < out.e.size(); ++k) {
    const int hi = static_cast<int>(k) - gap;
    const int lo = std::max(0, hi - span);
    if (hi <= lo) {
      out.bg[k] = out.e[0];
      continue;
    }
    buf.assign(out.e.begin() + lo, out.e.begin() + hi);
    out.bg[k] = UpperMedian(buf);
  }
  return out;
}
// The sample at time t of audio starting at t0, clamped to ±2^50: a window far off the clip, or
// not finite, clamps instead of overflowing.
int64_t SampleIndex(double t, double t0, int rate) {
  const double i = (t - t0) * rate;
  if (!(i > -1e15)) return -(int64_t{1} << 50);  // also NaN
  if (!(i < 1e15)) return int64_t{1} << 50;
  return static_cast<int64_t>(std::llround(i));
}
}  // namespace

void OnsetOptions::Check() const {
  // Every field: finite and in the range where it means what its comment says (a NaN would
  // silently turn every comparison false).
  auto in = [](double v, double lo, double hi) { return std::isfinite(v) && v >= lo && v <= hi; };
  CheckOption(in(highpass_hz, 1, 20000) && in(aic_highpass_hz, 1, 20000), kComponent,
              "highpass_hz and aic_highpass_hz must lie in [1, 20000] Hz");
  CheckOption(in(hop_ms, 0.01, 100) && in(window_ms, hop_ms, 1000) &&
                  in(detect_window_ms, 0.01, 1000) && in(band_window_ms, 0.01, 1000),
              kComponent, "bad onset frame sizes (hop_ms <= window_ms, every window in (0, 1 s])");
  CheckOption(in(background_ms, 1, 10000) && in(refractory_ms, 0, 10000) && in(ring_ms, 0, 1000),
              kComponent, "background_ms, refractory_ms and ring_ms must lie in their ranges");
  CheckOption(in(refine_before_ms, 0.01, 1000) && in(refine_after_ms, 0.01, 1000), kComponent,
              "refine window must be > 0");
  // A threshold too high to reach (1e9 dB) turns its test off: no upper bound.
  constexpr double kNoBound = std::numeric_limits<double>::max();
  CheckOption(in(min_jump_db, 0, kNoBound) && in(window_jump_db, 0, kNoBound) &&
                  in(strong_margin_db, 0, kNoBound) && in(sure_jump_db, 0, kNoBound) &&
                  in(ring_test_min_db, 0, kNoBound) && in(pre_echo_db, 0, kNoBound) &&
                  in(ring_min_db, -kNoBound, 0),
              kComponent, "dB thresholds must be finite and >= 0 (ring_min_db <= 0)");
  CheckOption(in(strong_share, 0, 1), kComponent, "strong_share must lie in [0, 1]");
  CheckOption(ring_whiten_decay_db >= 0 && in(ring_span_ms, 1, 1000), kComponent,
              "ring_whiten_decay_db must be >= 0, ring_span_ms in [1, 1000]");
  CheckOption(whiten_order >= 0 && whiten_order <= 256 && whiten_fallback_order >= 0 &&
                  whiten_fallback_order <= 256 && in(whiten_fit_ms, 1, 10000),
              kComponent, "whitening orders must lie in [0, 256] and whiten_fit_ms in [1, 10000]");
  CheckOption(in(arrival_window_ms, 0.05, 100) && in(arrival_back_ms, 0, 1000) &&
                  in(arrival_gap_ms, 0, 100) && in(arrival_margin_db, -60, 60) &&
                  in(arrival_bg_percentile, 50, 100) && in(arrival_step_db, 0, kNoBound),
              kComponent,
              "arrival_* out of range (window (0, 100] ms, back [0, 1000] ms, gap [0, 100] ms, "
              "margin [-60, 60] dB, percentile [50, 100])");
  CheckOption(in(band_z, 0, kNoBound) && in(band_lowest_hz, 20, 20000), kComponent,
              "band_z must be finite and >= 0 and band_lowest_hz lie in [20, 20000]");
}

std::vector<double> PredictionErrorFilter(const double* x, size_t n, int order) {
  std::vector<double> a{1.0};
  if (order <= 0 || n < 4 * static_cast<size_t>(order)) return a;
  std::vector<double> w(n);
  for (size_t i = 0; i < n; ++i)
    w[i] =
        x[i] *
        (0.5 - 0.5 * std::cos(2 * kPi * (static_cast<double>(i) + 0.5) / static_cast<double>(n)));
  std::vector<double> r(static_cast<size_t>(order) + 1, 0.0);
  for (int k = 0; k <= order; ++k) {
    for (size_t i = static_cast<size_t>(k); i < n; ++i)
      r[static_cast<size_t>(k)] += w[i] * w[i - static_cast<size_t>(k)];
  }
  if (r[0] <= 1e-30) return a;
  r[0] *= 1.0 + 1e-9;  // a touch of white noise keeps the recursion stable
  a.assign(static_cast<size_t>(order) + 1, 0.0);
  a[0] = 1.0;
  double err = r[0];
  std::vector<double> prev;
  for (int i = 1; i <= order; ++i) {
    double acc = r[static_cast<size_t>(i)];
    for (int j = 1; j < i; ++j) acc += a[static_cast<size_t>(j)] * r[static_cast<size_t>(i - j)];
    const double k = -acc / err;
    prev = a;
    for (int j = 1; j < i; ++j)
      a[static_cast<size_t>(j)] =
          prev[static_cast<size_t>(j)] + k * prev[static_cast<size_t>(i - j)];
    a[static_cast<size_t>(i)] = k;
    err *= 1 - k * k;
    if (err <= 1e-30) break;
  }
  return a;
}

OnsetDetector::OnsetDetector(const OnsetOptions& options) : o_(options) { o_.Check(); }

std::vector<AudioCandidate> OnsetDetector::Candidates(const std::vector<float>& audio, int rate,
                                                      double t0) const {
  std::vector<AudioCandidate> out;
  if (audio.size() < 64) return out;
  const std::vector<double> y = HighPass(audio, rate, o_.highpass_hz);
  const Energy en = Frames(y, rate, o_, 0, y.size());
  const int local = std::max(1, static_cast<int>(2.0 / o_.hop_ms));
  const int refractory = static_cast<int>(o_.refractory_ms / o_.hop_ms);
  int last = -1000000;
  double last_db = -1e9;
  for (int k = 0; k < static_cast<int>(en.e.size()); ++k) {
    const double db = 10 * std::log10(en.e[static_cast<size_t>(k)] / en.bg[static_cast<size_t>(k)]);
    if (db < o_.min_jump_db) continue;
    bool is_max = true;
    for (int j = std::max(0, k - local);
         j <= std::min(static_cast<int>(en.e.size()) - 1, k + local) && is_max; ++j) {
      const double dj =
          10 * std::log10(en.e[static_cast<size_t>(j)] / en.bg[static_cast<size_t>(j)]);
      if (dj > db) is_max = false;
    }
    if (!is_max) continue;
    if (k - last < refractory && db < last_db + 6) continue;
    out.push_back({t0 + static_cast<double>(k) * en.hop / rate, db});
    last = k;
    last_db = db;
  }
  return out;
}

namespace {
// How far the high-passed level falls over the last ring_span_ms before the window, first half
// to second half (dB): an earlier impact still ringing decays, ambient noise does not.
double DecayBeforeDb(const std::vector<float>& audio, int rate, double t0, double wb,
                     const OnsetOptions& o) {
  const int64_t n = static_cast<int64_t>(audio.size());
  const int64_t pre = static_cast<int64_t>(o.ring_span_ms * 1e-3 * rate);
  const int64_t lead = static_cast<int64_t>(kContextPadS * rate);  // the filter settles
  const int64_t end = std::clamp<int64_t>(SampleIndex(wb, t0, rate), 0, n);
  const int64_t b = end - pre - lead;
  if (b < 0) return 0;
  const std::vector<float> part(audio.begin() + b, audio.begin() + end);
  const std::vector<double> y = HighPass(part, rate, o.highpass_hz);
  double first = 0, second = 0;
  const size_t mid = static_cast<size_t>(lead + pre / 2);
  for (size_t i = static_cast<size_t>(lead); i < y.size(); ++i)
    (i < mid ? first : second) += y[i] * y[i];
  return first > 0 && second > 0 ? 10 * std::log10(first / second) : 0.0;
}
}  // namespace

Onset OnsetDetector::Detect(const std::vector<float>& audio, int rate, double t0, double wb,
                            double we) const {
  // A window that opens on a decaying ring (a bounce after a louder hit) is heard whitened
  // first: the ring is predictable, the new impact is not, and the plain energy split of a sound
  // riding on a ring is as likely to land in the ring's beats.
  const bool ring = o_.ring_whiten_decay_db > 0 && o_.whiten_fallback_order > 0 &&
                    DecayBeforeDb(audio, rate, t0, wb, o_) >= o_.ring_whiten_decay_db;
  const int first_order = ring ? o_.whiten_fallback_order : o_.whiten_order;
  const int second_order = ring ? o_.whiten_order : o_.whiten_fallback_order;
  Onset on = DetectWith(audio, rate, t0, wb, we, first_order);
  if (on.confidence <= 0 && (second_order > 0 || ring) && first_order != second_order) {
    on = DetectWith(audio, rate, t0, wb, we, second_order);
  }
  if (on.confidence <= 0 && o_.band_z > 0) on = DetectInBands(audio, rate, t0, wb, we);
  return on;
}

Onset OnsetDetector::DetectInBands(const std::vector<float>& audio, int rate, double t0, double wb,
                                   double we) const {
  // A weak impact's energy sits in its modes while the ambient noise spreads over every octave:
  // in the right octave it stands out where the whole band shows nothing. Per octave, the level
  // of each window against the median and spread (MAD) of the same octave's recent past; the
  // earliest window `band_z` spreads over it, in any octave, is the sound.
  Onset best;
  const int64_t n = static_cast<int64_t>(audio.size());
  auto idx = [&](double t) { return SampleIndex(t, t0, rate); };
  const int64_t pre = static_cast<int64_t>(o_.background_ms * 1e-3 * rate);
  const int64_t gap = static_cast<int64_t>(kBackgroundGapS * rate);
  const int64_t b = std::clamp<int64_t>(idx(wb) - pre - gap, 0, n);
  const int64_t e = std::clamp<int64_t>(idx(we) + static_cast<int64_t>(kContextPadS * rate), 0, n);
  const int64_t wb_i = std::clamp<int64_t>(idx(wb), 0, n) - b;
  const int64_t we_i = std::clamp<int64_t>(idx(we), 0, n) - b;
  const int win = std::max(16, static_cast<int>(std::lround(o_.band_window_ms * 1e-3 * rate)));
  const int hop = std::max(1, static_cast<int>(std::lround(o_.hop_ms * 1e-3 * rate)));
  // The background reaches back gap + pre before the window's first step.
  if (we_i - wb_i < win || wb_i < pre + gap) return best;
  const std::vector<float> part(audio.begin() + b, audio.begin() + e);
  int64_t first = -1;
  double z_first = 0, db_first = 0;
  std::vector<double> y_first;
  std::vector<double> past;
  for (double lo = o_.band_lowest_hz; 2 * lo <= 0.45 * rate; lo *= 2) {
    std::vector<double> y = BandPass(part, rate, lo, 2 * lo);
    std::vector<double> cum(y.size() + 1, 0.0);
    for (size_t i = 0; i < y.size(); ++i) cum[i + 1] = cum[i] + y[i] * y[i];
    auto level_db = [&](int64_t a) {
      return 10 *
             std::log10((cum[static_cast<size_t>(a + win)] - cum[static_cast<size_t>(a)]) / win +
                        1e-30);
    };
    const int64_t last =
        std::min<int64_t>(first >= 0 ? first : we_i, static_cast<int64_t>(y.size()) - win);
    for (int64_t i = wb_i; i < last; i += hop) {
      PastLevels(level_db, i, gap, pre, win, &past);
      if (past.size() < 8) continue;
      const double med = UpperMedian(past);
      for (double& v : past) v = std::abs(v - med);
      const double spread = std::max(kMadToSigma * UpperMedian(past), 0.5);
      const double z = (level_db(i) - med) / spread;
      if (z >= o_.band_z) {
        first = i;
        z_first = z;
        db_first = level_db(i) - med;
        y_first = std::move(y);
        break;
      }
    }
  }
  if (first < 0) return best;
  // To the sample in that octave (the whole band is noise at this level).
  const int64_t lo =
      std::max<int64_t>(1, first - static_cast<int64_t>(o_.refine_before_ms * 1e-3 * rate));
  const int64_t hi =
      std::min<int64_t>(static_cast<int64_t>(y_first.size()) - 1,
                        first + win + static_cast<int64_t>(o_.refine_after_ms * 1e-3 * rate));
  const int64_t pick = Aic(y_first, lo, hi - lo).Split(0, hi - lo);
  if (pick < 0) return best;
  best.t_s = t0 + static_cast<double>(b + lo + pick) / rate;
  best.strength_db = db_first;
  // Heard only in one octave: little confidence, however far over its spread.
  best.confidence = std::clamp(0.05 + 0.01 * (z_first - o_.band_z), 0.05, 0.2);
  return best;
}

namespace {
// One detection's view of the audio: the window [wb_i, we_i] with its background and context
// before it (`part` starts at sample b of the track), high-passed and, with whiten_order > 0,
// AR-whitened; its cumulative energy for frames of any length.
struct OnsetSignal {
  OnsetSignal(const OnsetOptions& options, int rate_hz, int order)
      : o(options), rate(rate_hz), whiten_order(order) {}
  const OnsetOptions& o;
  int rate = 0;
  int whiten_order = 0;
  int64_t b = 0, wb_i = 0, we_i = 0;
  int64_t pre = 0;  // background span before a level
  int64_t gap = 0;  // skipped before a level, so an onset's own rise is not its background
  std::vector<float> part;
  std::vector<double> y, cum;
  int short_win = 0, hop = 1;

  int64_t size() const { return static_cast<int64_t>(y.size()); }
  double Energy(int64_t a, int w) const {
    return (cum[static_cast<size_t>(a + w)] - cum[static_cast<size_t>(a)]) / w + 1e-20;
  }
  // Whitening fitted on the background that ends `gap` before the window opens.
  std::vector<double> Whiten(std::vector<double> x) const {
    if (whiten_order <= 0) return x;
    const int64_t fit = static_cast<int64_t>(o.whiten_fit_ms * 1e-3 * rate);
    const int64_t f1 = std::max<int64_t>(0, wb_i - gap);
    const int64_t f0 = std::max<int64_t>(0, f1 - fit);
    const std::vector<double> a =
        PredictionErrorFilter(x.data() + f0, static_cast<size_t>(f1 - f0), whiten_order);
    std::vector<double> out(x.size(), 0.0);
    for (size_t i = 0; i < x.size(); ++i) {
      double v = 0;
      for (size_t k = 0; k < a.size() && k <= i; ++k) v += a[k] * x[i - k];
      out[i] = v;
    }
    return out;
  }
};

// The window [wb, we] of `audio` (starting at t0) cut with its background and context and
// filtered; false when the window or its background is too short to judge.
bool CutWindow(const std::vector<float>& audio, double t0, double wb, double we, OnsetSignal* s) {
  const int rate = s->rate;
  const int64_t n = static_cast<int64_t>(audio.size());
  auto idx = [&](double t) { return SampleIndex(t, t0, rate); };
  s->pre = static_cast<int64_t>(s->o.background_ms * 1e-3 * rate);
  s->b = std::clamp<int64_t>(idx(wb) - s->pre - static_cast<int64_t>(kContextPadS * rate), 0, n);
  const int64_t e = std::clamp<int64_t>(idx(we) + static_cast<int64_t>(kContextPadS * rate), 0, n);
  s->wb_i = std::clamp<int64_t>(idx(wb), 0, n) - s->b;
  s->we_i = std::clamp<int64_t>(idx(we), 0, n) - s->b;
  if (s->we_i - s->wb_i < kMinSpanSamples || s->wb_i < kMinSpanSamples) return false;
  s->part.assign(audio.begin() + s->b, audio.begin() + e);
  s->gap = static_cast<int64_t>(kBackgroundGapS * rate);
  s->y = s->Whiten(HighPass(s->part, rate, s->o.highpass_hz));
  s->short_win = std::max(8, static_cast<int>(std::lround(s->o.detect_window_ms * 1e-3 * rate)));
  s->hop = std::max(1, s->short_win / 4);
  s->cum.assign(s->y.size() + 1, 0.0);
  for (size_t i = 0; i < s->y.size(); ++i) s->cum[i + 1] = s->cum[i] + s->y[i] * s->y[i];
  return true;
}

// An excursion over the bar: where it starts and how far it rises. Two measures, not to be mixed
// (the bars differ per scale): how far over its scale's bar (for "near the strongest") and how
// far over its background (for "sure" and the strength).
struct Excursion {
  int64_t start;
  double peak_db;     // over the bar, best scale
  double over_bg_db;  // over the background, best scale
};

// Every excursion over the bar in the window. Energy frames at two scales, each against its own
// recent past (the median over the preceding background span, skipping the last 3 ms): an
// impact is a sudden jump; wind gusts and the tail of an earlier impact change slowly. The short
// scale localises, the long scale hears weak impacts (more of their energy, steadier noise).
std::vector<Excursion> FindExcursions(const OnsetSignal& s) {
  struct Scale {
    int win;
    double bar_db;
  };
  const Scale scales[2] = {
      {s.short_win, s.o.window_jump_db},
      {kLongScaleWindows * s.short_win, s.o.window_jump_db - kLongScaleBarDropDb}};
  std::vector<Excursion> excursions;
  const int64_t last =
      std::min<int64_t>(s.we_i, s.size() - int64_t{kLongScaleWindows} * s.short_win);
  std::vector<double> past;
  bool inside = false, tail = false;
  double tail_floor_db = 0;
  for (int64_t i = s.wb_i; i <= last; i += s.hop) {
    double db_best = -1e9, bg_best = -1e9;
    bool over = false;
    for (const Scale& sc : scales) {
      PastLevels([&](int64_t k) { return s.Energy(k, sc.win); }, i, s.gap, s.pre, sc.win, &past);
      if (past.size() < 4) continue;
      const double db = 10 * std::log10(s.Energy(i, sc.win) / UpperMedian(past));
      db_best = std::max(db_best, db - sc.bar_db);
      bg_best = std::max(bg_best, db);
      over |= db >= sc.bar_db;
    }
    // Over the bar as the window opens: an earlier sound still ringing (it began before the
    // window), not an onset in it. What rises after it has fallen back is, and so is a sound
    // that rises out of it by the bar again (an impact arriving while the tail still rings).
    if (i == s.wb_i && over && s.o.skip_open_tail) {
      tail = true;
      tail_floor_db = db_best;
    }
    if (tail) {
      tail_floor_db = std::min(tail_floor_db, db_best);
      if (over && db_best < tail_floor_db + s.o.window_jump_db) continue;
      tail = false;
      inside = false;
    }
    if (over && !inside) excursions.push_back({i, db_best, bg_best});
    if (over) {
      excursions.back().peak_db = std::max(excursions.back().peak_db, db_best);
      excursions.back().over_bg_db = std::max(excursions.back().over_bg_db, bg_best);
    }
    inside = over;
  }
  return excursions;
}

// A collision rings (its modes decay over 10 ms and more); a clap or a click is gone in a few
// ms. Where the jump is loud enough to tell, what does not ring is dropped.
bool Rings(const OnsetSignal& s, const Excursion& x) {
  if (x.over_bg_db < s.o.ring_test_min_db) return true;
  const int64_t ring = static_cast<int64_t>(s.o.ring_ms * 1e-3 * s.rate);
  int64_t pk = x.start;
  double pe = 0;
  for (int64_t i = x.start;
       i <= x.start + static_cast<int64_t>(kRingPeakSearchS * s.rate) && i + s.short_win < s.size();
       i += s.hop) {
    if (s.Energy(i, s.short_win) > pe) {
      pe = s.Energy(i, s.short_win);
      pk = i;
    }
  }
  if (pk + ring + s.short_win >= s.size()) return true;
  std::vector<double> past;
  PastLevels([&](int64_t k) { return s.Energy(k, s.short_win); }, x.start, s.gap, s.pre,
             s.short_win, &past);
  if (past.empty()) return true;
  const double bgl = UpperMedian(past);
  const double later = std::max(s.Energy(pk + ring, s.short_win) - bgl, 1e-30);
  return 10 * std::log10(later / std::max(pe - bgl, 1e-30)) > s.o.ring_min_db;
}

// The earliest strong one of the excursions that ring: near the strongest, or an unmistakable
// impact in its own right (what follows may be louder: a knock near the phone drowns a far
// impact by 10 dB and more). Noise crosses the bar too, but barely: near the strongest is also
// at least half as far over the bar as the strongest (a weak impact's margin would let any noise
// crossing in). Null when none is.
std::optional<Excursion> EarliestStrong(const OnsetSignal& s,
                                        const std::vector<Excursion>& excursions) {
  std::vector<Excursion> kept;
  for (const Excursion& x : excursions) {
    if (Rings(s, x)) kept.push_back(x);
  }
  double strongest = -1e9;
  for (const Excursion& x : kept) strongest = std::max(strongest, x.peak_db);
  const double strong = std::max(strongest - s.o.strong_margin_db, s.o.strong_share * strongest);
  for (const Excursion& x : kept) {
    if (x.peak_db >= strong || x.over_bg_db >= s.o.sure_jump_db) return x;
  }
  return std::nullopt;
}

// The transient itself: the loudest short frame in the few ms after the first jump (what jumped
// first may be AAC's pre-echo of it).
int64_t TransientPeak(const OnsetSignal& s, int64_t first) {
  int64_t peak = first;
  double loudest = 0;
  for (int64_t i = first;
       i + s.short_win < s.size() && i <= first + static_cast<int64_t>(kTransientSearchS * s.rate);
       i += s.hop) {
    const double e2 = s.Energy(i, s.short_win);
    if (e2 > loudest) {
      loudest = e2;
      peak = i;
    }
  }
  return peak;
}

// AAC spreads a transient's quantisation noise a few ms ahead of it (pre-echo), 20-30 dB down:
// when what follows the AIC pick is far weaker than the transient itself, the pick found the
// pre-echo; split again between it and the transient.
int64_t PastPreEcho(const Aic& aic, int64_t pick, int64_t m, int rate, double pre_echo_db) {
  const int64_t ms1 = std::max<int64_t>(8, rate / 1000);
  for (int pass = 0; pass < kPreEchoPasses; ++pass) {
    int64_t peak_at = pick;
    double peak_e = 0;
    for (int64_t k = pick; k + ms1 <= m; k += ms1 / 4) {
      const double e2 = aic.Var(k, k + ms1);
      if (e2 > peak_e) {
        peak_e = e2;
        peak_at = k;
      }
    }
    const double head = aic.Var(pick, std::min(m, pick + ms1));
    if (peak_at <= pick + ms1 || peak_e < head * std::pow(10.0, pre_echo_db / 10.0)) break;
    const int64_t again = aic.Split(pick, std::min(m, peak_at + ms1));
    if (again <= pick) break;
    pick = again;
  }
  return pick;
}
// The first arrival before `pick` (sample of s.y): back from it while arrival-window frames stay
// over the background's high percentile level by the margin (short dips allowed), then the AIC
// split in the span where the sound emerged. `pick` itself when nothing earlier stands out.
int64_t FirstArrival(const OnsetSignal& s, int64_t pick, int64_t excursion_start) {
  const OnsetOptions& o = s.o;
  const int win = std::max(4, static_cast<int>(std::lround(o.arrival_window_ms * 1e-3 * s.rate)));
  const int hop = std::max(1, win / 4);
  auto level_db = [&](int64_t a) { return 10 * std::log10(s.Energy(a, win)); };
  // The background: frames over the span before the excursion began (its own rise excluded).
  std::vector<double> past;
  PastLevels(level_db, excursion_start, s.gap, s.pre, win, &past);
  if (past.size() < 8) return pick;
  // A sharp step at the pick (the frame after it this much over the frame before) is an onset
  // already: what lies before it is AAC's pre-echo, flat and far under the transient, not a
  // lead-in (real attacks build up in steps of a few dB per half millisecond).
  if (pick - win >= 0 && pick + win <= s.size() &&
      level_db(pick) - level_db(pick - win) >= o.arrival_step_db)
    return pick;
  const double bar_db = Percentile(past, o.arrival_bg_percentile) + o.arrival_margin_db;
  const int64_t floor_i = std::max<int64_t>(
      {int64_t{0}, pick - static_cast<int64_t>(o.arrival_back_ms * 1e-3 * s.rate),
       excursion_start - static_cast<int64_t>(o.arrival_back_ms * 1e-3 * s.rate)});
  const int64_t gap = static_cast<int64_t>(o.arrival_gap_ms * 1e-3 * s.rate);
  // The frame ending at the pick is where the sound already is; go back from there.
  int64_t earliest = -1;
  for (int64_t a = pick - win; a >= floor_i; a -= hop) {
    if (level_db(a) >= bar_db) {
      earliest = a;
    } else if (earliest < 0 || earliest - a > gap) {
      break;
    }
  }
  if (earliest < 0) return pick;
  // To the sample: the AIC split of [earliest - win, earliest + 2 win), where noise turns into
  // the sound's first arrival (also when that is less than a frame before the pick: a gradual
  // rise pulls the first split late).
  const int64_t lo = std::max<int64_t>(0, earliest - win);
  const int64_t hi = std::min<int64_t>(s.size(), earliest + int64_t{2} * win);
  if (hi - lo < kMinAicSpan) return pick;
  const Aic aic(s.y, lo, hi - lo);
  const int64_t split = aic.Split(0, hi - lo);
  return split < 0 ? pick : std::min(pick, lo + split);
}
}  // namespace

// Paper §IV-B: the audio time of the impact, in four steps: excursions over the background
// (FindExcursions), the earliest strong one that rings (EarliestStrong), its transient
// (TransientPeak), and the sample of its first arrival by AIC (past AAC's pre-echo).
Onset OnsetDetector::DetectWith(const std::vector<float>& audio, int rate, double t0, double wb,
                                double we, int whiten_order) const {
  Onset best;
  OnsetSignal s(o_, rate, whiten_order);
  if (!CutWindow(audio, t0, wb, we, &s)) return best;
  const std::optional<Excursion> first = EarliestStrong(s, FindExcursions(s));
  if (!first) return best;
  const int64_t peak = TransientPeak(s, first->start);
  // AIC picker (Maeda 1985): the split into two stationary parts with the least total
  // log-variance, on the high-passed signal where the contact click dominates.
  // (By default the same filter as the detection's: then it is y itself.)
  const bool same_filter = o_.aic_highpass_hz == o_.highpass_hz;
  const std::vector<double> z_own =
      same_filter ? std::vector<double>{} : s.Whiten(HighPass(s.part, rate, o_.aic_highpass_hz));
  const std::vector<double>& z = same_filter ? s.y : z_own;
  const int64_t lo =
      std::max<int64_t>(1, first->start - static_cast<int64_t>(o_.refine_before_ms * 1e-3 * rate));
  const int64_t hi = std::min<int64_t>(
      static_cast<int64_t>(z.size()) - 1,
      peak + s.short_win + static_cast<int64_t>(o_.refine_after_ms * 1e-3 * rate));
  const int64_t m = hi - lo;
  if (m < kMinAicSpan) return best;
  const Aic aic(z, lo, m);
  int64_t pick = aic.Split(0, m);
  if (pick < 0) return best;
  pick = PastPreEcho(aic, pick, m, rate, o_.pre_echo_db);
  int64_t at = lo + pick;  // sample of s.part
  if (o_.first_arrival && same_filter) at = FirstArrival(s, at, first->start);
  best.t_s = t0 + static_cast<double>(s.b + at) / rate;
  best.strength_db = first->over_bg_db;
  // From the margin over the bar: every excursion that crossed it is heard (confidence > 0).
  best.confidence = std::clamp(
      (first->peak_db + o_.window_jump_db - kConfidenceFloorDb) / kConfidenceSpanDb, 0.0, 1.0);
  return best;
}

}  // namespace avd::pipeline
