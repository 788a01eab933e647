// Kinematic fits shared by the frame level (§IV-B: which frames bracket the contact) and the ms
// level (§IV-C: when, between them, the pre- and post-collision motions meet): lines and
// parabolas through a coordinate's samples over time. Internal to the pipeline.
#pragma once

#include <cmath>
#include <limits>
#include <opencv2/core.hpp>
#include <vector>

namespace avd::pipeline::fit {

struct Line {
  double a = 0, b = 0;  // value = a + b (t - t_ref)
};

// Least squares line through (t - ref, y).
inline Line FitLine(const std::vector<double>& t, const std::vector<double>& y, double ref) {
  const size_t n = t.size();
  double st = 0, sy = 0, stt = 0, sty = 0;
  for (size_t i = 0; i < n; ++i) {
    const double x = t[i] - ref;
    st += x;
    sy += y[i];
    stt += x * x;
    sty += x * y[i];
  }
  Line l;
  const double den = n * stt - st * st;
  l.b = std::abs(den) > 1e-18 ? (n * sty - st * sy) / den : 0.0;
  l.a = (sy - l.b * st) / n;
  return l;
}

// Where a set of per-dimension pre/post lines meet best: least squares over the dimensions,
// each weighted by `weight` (empty: all alike).
inline double Meet(const std::vector<Line>& pre, const std::vector<Line>& post, double ref,
                   const std::vector<double>& weight = {}) {
  double num = 0, den = 0;
  for (size_t d = 0; d < pre.size(); ++d) {
    const double da = pre[d].a - post[d].a, db = pre[d].b - post[d].b;
    const double w = weight.empty() ? 1.0 : weight[d];
    num += w * da * db;
    den += w * db * db;
  }
  return den > 1e-18 ? ref - num / den : std::numeric_limits<double>::quiet_NaN();
}

// Meet where the pre side of some dimensions is a line plus c u^2 (u = t - ref; c per dimension,
// 0 for a line) and the post side a line: Newton's method on the pre curves' tangents, from where
// the lines meet (a parabola meets a line once in a bracket: a few steps suffice).
inline double MeetCurved(const std::vector<Line>& pre, const std::vector<double>& c,
                         const std::vector<Line>& post, double ref,
                         const std::vector<double>& weight = {}) {
  double tau = Meet(pre, post, ref, weight);
  for (int step = 0; step < 4 && std::isfinite(tau); ++step) {
    const double u = tau - ref;
    std::vector<Line> tangent = pre;
    for (size_t d = 0; d < pre.size(); ++d) {
      tangent[d].a = pre[d].a - c[d] * u * u;
      tangent[d].b = pre[d].b + 2 * c[d] * u;
    }
    tau = Meet(tangent, post, ref, weight);
  }
  return tau;
}

inline double SquaredResidual(const Line& l, const std::vector<double>& t,
                              const std::vector<double>& y, double ref) {
  double sum = 0;
  for (size_t i = 0; i < t.size(); ++i) sum += std::pow(y[i] - (l.a + l.b * (t[i] - ref)), 2);
  return sum;
}

// The least-squares parabola through (t - ref, y): its sum of squared residuals, and its u^2
// coefficient in `c` (per s^2) when asked.
inline double ParabolaResidual(const std::vector<double>& t, const std::vector<double>& y,
                               double ref, double* c = nullptr) {
  cv::Mat a(static_cast<int>(t.size()), 3, CV_64F), b(static_cast<int>(t.size()), 1, CV_64F);
  for (size_t i = 0; i < t.size(); ++i) {
    const double x = (t[i] - ref) * 100.0;  // scaled to keep the system well conditioned
    a.at<double>(static_cast<int>(i), 0) = 1;
    a.at<double>(static_cast<int>(i), 1) = x;
    a.at<double>(static_cast<int>(i), 2) = x * x;
    b.at<double>(static_cast<int>(i), 0) = y[i];
  }
  cv::Mat coef;
  const bool solved = cv::solve(a, b, coef, cv::DECOMP_SVD);
  if (c) *c = solved ? coef.at<double>(2, 0) * 1e4 : std::numeric_limits<double>::quiet_NaN();
  const cv::Mat r = a * coef - b;
  return r.dot(r);
}

// The image acceleration c shared by the two sides of a contact (gravity: the same body, the same
// pull, before and after): least squares of y = a1 + b1 u + c u^2 over the `pre` samples and
// y = a2 + b2 u + c u^2 over the `post` ones (u = t - ref). NaN unless the five unknowns are
// overdetermined (six samples or more, two on each side at least).
inline double SharedCurvature(const std::vector<double>& tp, const std::vector<double>& yp,
                              const std::vector<double>& tq, const std::vector<double>& yq,
                              double ref, double* rms = nullptr) {
  const size_t n = tp.size() + tq.size();
  if (n < 6 || tp.size() < 2 || tq.size() < 2) return std::numeric_limits<double>::quiet_NaN();
  cv::Mat a = cv::Mat::zeros(static_cast<int>(n), 5, CV_64F), b(static_cast<int>(n), 1, CV_64F);
  int row = 0;
  auto add = [&](const std::vector<double>& t, const std::vector<double>& y, int side) {
    for (size_t i = 0; i < t.size(); ++i, ++row) {
      const double u = (t[i] - ref) * 100.0;  // scaled to keep the system well conditioned
      a.at<double>(row, 2 * side) = 1;
      a.at<double>(row, 2 * side + 1) = u;
      a.at<double>(row, 4) = u * u;
      b.at<double>(row, 0) = y[i];
    }
  };
  add(tp, yp, 0);
  add(tq, yq, 1);
  cv::Mat coef;
  if (!cv::solve(a, b, coef, cv::DECOMP_SVD)) return std::numeric_limits<double>::quiet_NaN();
  if (rms) {
    const cv::Mat r = a * coef - b;
    *rms = std::sqrt(r.dot(r) / static_cast<double>(n - 5));
  }
  return coef.at<double>(4, 0) * 1e4;  // per s^2
}

// The other reading of a contact's track: a free flight before (y = a1 + b1 u + c u^2) and no
// flight after (y = a2 + b2 u: the object at rest, or sliding). Same five unknowns, same rules
// as SharedCurvature; `rms` over both sides.
inline double PreCurvature(const std::vector<double>& tp, const std::vector<double>& yp,
                           const std::vector<double>& tq, const std::vector<double>& yq, double ref,
                           double* rms = nullptr) {
  const size_t n = tp.size() + tq.size();
  if (n < 6 || tp.size() < 3 || tq.size() < 2) return std::numeric_limits<double>::quiet_NaN();
  double c = 0;
  const double pre = ParabolaResidual(tp, yp, ref, &c);
  if (rms) {
    const double post = SquaredResidual(FitLine(tq, yq, ref), tq, yq, ref);
    *rms = std::sqrt((pre + post) / static_cast<double>(n - 5));
  }
  return c;
}

}  // namespace avd::pipeline::fit
