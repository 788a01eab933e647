#include "libavd/core/filters.h"

#include <cmath>
#include <numbers>

namespace avd {
namespace {
constexpr double kPi = std::numbers::pi;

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

// RBJ (Audio EQ Cookbook) high- or low-pass section: the two differ only in the numerator.
Biquad PassSection(bool high, double fc, double q, int rate) {
  const double w = 2 * kPi * fc / rate;
  const double alpha = std::sin(w) / (2 * q);
  const double c = std::cos(w);
  const double a0 = 1 + alpha;
  const double k = high ? (1 + c) : (1 - c);
  Biquad b{};
  b.b0 = k / 2 / a0;
  b.b1 = (high ? -k : k) / a0;
  b.b2 = k / 2 / a0;
  b.a1 = -2 * c / a0;
  b.a2 = (1 - alpha) / a0;
  return b;
}

// Butterworth sections (poles in pairs): a high-pass at lo_hz and/or a low-pass at hi_hz (<= 0:
// none), run forward.
std::vector<double> Butterworth(const std::vector<float>& x, int rate, double lo_hz, double hi_hz,
                                int order) {
  std::vector<Biquad> sections;
  for (int k = 0; k < order / 2; ++k) {
    const double q = 1.0 / (2.0 * std::sin(kPi * (2.0 * k + 1) / (2.0 * order)));
    if (lo_hz > 0) sections.push_back(PassSection(true, lo_hz, q, rate));
    if (hi_hz > 0) sections.push_back(PassSection(false, hi_hz, q, rate));
  }
  std::vector<double> y(x.size());
  for (size_t i = 0; i < x.size(); ++i) {
    double v = x[i];
    for (Biquad& s : sections) v = s.Step(v);
    y[i] = v;
  }
  return y;
}
}  // namespace

std::vector<double> HighPass(const std::vector<float>& x, int rate, double fc, int order) {
  return Butterworth(x, rate, fc, 0.0, order);
}

std::vector<double> BandPass(const std::vector<float>& x, int rate, double lo_hz, double hi_hz,
                             int order) {
  return Butterworth(x, rate, lo_hz, hi_hz, order);
}

}  // namespace avd
