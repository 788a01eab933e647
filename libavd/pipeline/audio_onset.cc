#include "libavd/pipeline/audio_onset.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "libavd/core/error.h"

namespace avd::pipeline {
namespace {
constexpr const char* kComponent = "pipeline.onset";
constexpr double kPi = 3.14159265358979323846;

struct Biquad {
  double b0, b1, b2, a1, a2;
  double z1 = 0, z2 = 0;
  double Step(double x) {
    const double y = b0 * x + z1;
    z1 = b1 * x - a1 * y + z2;
    z2 = b2 * x - a2 * y;
    return y;
  }
};

// RBJ high-pass section.
Biquad HighPassSection(double fc, double q, int rate) {
  const double w = 2 * kPi * fc / rate;
  const double alpha = std::sin(w) / (2 * q);
  const double c = std::cos(w);
  const double a0 = 1 + alpha;
  Biquad b{};
  b.b0 = (1 + c) / 2 / a0;
  b.b1 = -(1 + c) / a0;
  b.b2 = (1 + c) / 2 / a0;
  b.a1 = -2 * c / a0;
  b.a2 = (1 - alpha) / a0;
  return b;
}

// Mean energy per hop and the background level before each hop (median of the preceding span,
// skipping the last few milliseconds so an onset's own rise is not its background).
struct Energy {
  std::vector<double> e, bg;
  int hop = 1, win = 1;
};

Energy Frames(const std::vector<double>& y, int rate, const OnsetOptions& o, size_t begin, size_t end) {
  Energy out;
  out.hop = std::max(1, static_cast<int>(std::lround(o.hop_ms * 1e-3 * rate)));
  out.win = std::max(out.hop, static_cast<int>(std::lround(o.window_ms * 1e-3 * rate)));
  for (size_t i = begin; i + static_cast<size_t>(out.win) <= end; i += static_cast<size_t>(out.hop)) {
    double s = 0;
    for (int k = 0; k < out.win; ++k) s += y[i + static_cast<size_t>(k)] * y[i + static_cast<size_t>(k)];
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
    std::nth_element(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(buf.size() / 2), buf.end());
    out.bg[k] = buf[buf.size() / 2];
  }
  return out;
}
}  // namespace

void OnsetOptions::Check() const {
  CheckOption(highpass_hz > 0 && hop_ms > 0 && window_ms >= hop_ms, kComponent, "bad onset filter or frame sizes");
  CheckOption(refine_before_ms > 0 && refine_after_ms > 0, kComponent, "refine window must be > 0");
}

std::vector<double> HighPass(const std::vector<float>& x, int rate, double fc, int order) {
  std::vector<Biquad> sections;
  // Butterworth poles as second-order sections.
  for (int k = 0; k < order / 2; ++k) {
    const double theta = kPi * (2.0 * k + 1) / (2.0 * order);
    sections.push_back(HighPassSection(fc, 1.0 / (2.0 * std::sin(theta)), rate));
  }
  std::vector<double> y(x.size());
  for (size_t i = 0; i < x.size(); ++i) {
    double v = x[i];
    for (Biquad& b : sections) v = b.Step(v);
    y[i] = v;
  }
  return y;
}

OnsetDetector::OnsetDetector(const OnsetOptions& options) : o_(options) { o_.Check(); }

std::vector<AudioCandidate> OnsetDetector::Candidates(const std::vector<float>& audio, int rate, double t0) const {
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
    for (int j = std::max(0, k - local); j <= std::min(static_cast<int>(en.e.size()) - 1, k + local) && is_max; ++j) {
      const double dj = 10 * std::log10(en.e[static_cast<size_t>(j)] / en.bg[static_cast<size_t>(j)]);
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

Onset OnsetDetector::Detect(const std::vector<float>& audio, int rate, double t0, double wb, double we) const {
  Onset best;
  const int64_t n = static_cast<int64_t>(audio.size());
  auto idx = [&](double t) { return static_cast<int64_t>(std::llround((t - t0) * rate)); };
  const int64_t pre = static_cast<int64_t>(o_.background_ms * 1e-3 * rate);
  const int64_t b = std::clamp<int64_t>(idx(wb) - pre - static_cast<int64_t>(0.02 * rate), 0, n);
  const int64_t e = std::clamp<int64_t>(idx(we) + static_cast<int64_t>(0.02 * rate), 0, n);
  const int64_t wb_i = std::clamp<int64_t>(idx(wb), 0, n) - b;
  const int64_t we_i = std::clamp<int64_t>(idx(we), 0, n) - b;
  if (we_i - wb_i < 32 || wb_i < 32) return best;
  const std::vector<float> part(audio.begin() + b, audio.begin() + e);
  const std::vector<double> y = HighPass(part, rate, o_.highpass_hz);
  // The background: the median energy over the span just before the window.
  const int win = std::max(8, static_cast<int>(std::lround(o_.detect_window_ms * 1e-3 * rate)));
  const int hop = std::max(1, win / 4);
  std::vector<double> bgv;
  for (int64_t i = std::max<int64_t>(0, wb_i - pre); i + win <= wb_i; i += hop) {
    double s2 = 0;
    for (int k = 0; k < win; ++k) s2 += y[static_cast<size_t>(i + k)] * y[static_cast<size_t>(i + k)];
    bgv.push_back(s2 / win);
  }
  if (bgv.empty()) return best;
  std::nth_element(bgv.begin(), bgv.begin() + static_cast<std::ptrdiff_t>(bgv.size() / 2), bgv.end());
  const double bg = bgv[bgv.size() / 2] + 1e-20;
  // The earliest frame in the window whose energy jumps over the bar, then the local maximum of
  // the jump right after it (the onset frame's strength).
  int64_t first = -1;
  double db_first = -1e9;
  for (int64_t i = wb_i; i + win <= std::min<int64_t>(we_i + win, static_cast<int64_t>(y.size())); i += hop) {
    double s2 = 0;
    for (int k = 0; k < win; ++k) s2 += y[static_cast<size_t>(i + k)] * y[static_cast<size_t>(i + k)];
    const double db = 10 * std::log10(s2 / win / bg);
    if (first < 0) {
      if (db >= o_.window_jump_db) {
        first = i;
        db_first = db;
      }
    } else if (db > db_first) {
      db_first = db;
    } else if (i > first + 4 * win) {
      break;
    }
  }
  if (first < 0) return best;
  // AIC picker (Maeda 1985): the split into two stationary parts with the least total
  // log-variance, on the high-passed signal where the contact click dominates.
  const std::vector<double> z = HighPass(part, rate, o_.aic_highpass_hz);
  const int64_t lo = std::max<int64_t>(1, first - static_cast<int64_t>(o_.refine_before_ms * 1e-3 * rate));
  const int64_t hi = std::min<int64_t>(static_cast<int64_t>(z.size()) - 1,
                                       first + win + static_cast<int64_t>(o_.refine_after_ms * 1e-3 * rate));
  const int64_t m = hi - lo;
  if (m < 16) return best;
  std::vector<double> c1(static_cast<size_t>(m + 1), 0.0), c2(static_cast<size_t>(m + 1), 0.0);
  for (int64_t i = 0; i < m; ++i) {
    const double v = z[static_cast<size_t>(lo + i)];
    c1[static_cast<size_t>(i + 1)] = c1[static_cast<size_t>(i)] + v;
    c2[static_cast<size_t>(i + 1)] = c2[static_cast<size_t>(i)] + v * v;
  }
  auto var = [&](int64_t a, int64_t bb) {  // [a, bb)
    const double cnt = static_cast<double>(bb - a);
    const double s1 = c1[static_cast<size_t>(bb)] - c1[static_cast<size_t>(a)];
    const double s2 = c2[static_cast<size_t>(bb)] - c2[static_cast<size_t>(a)];
    return std::max(s2 / cnt - (s1 / cnt) * (s1 / cnt), 1e-30);
  };
  double aic_best = std::numeric_limits<double>::infinity();
  int64_t pick = -1;
  for (int64_t k = 4; k < m - 4; ++k) {
    const double aic = static_cast<double>(k) * std::log(var(0, k)) + static_cast<double>(m - k) * std::log(var(k, m));
    if (aic < aic_best) {
      aic_best = aic;
      pick = k;
    }
  }
  if (pick < 0) return best;
  best.t_s = t0 + static_cast<double>(b + lo + pick) / rate;
  best.strength_db = db_first;
  best.confidence = std::clamp((db_first - 3.0) / 24.0, 0.0, 1.0);
  return best;
}

}  // namespace avd::pipeline
