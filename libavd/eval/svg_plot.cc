#include "libavd/eval/svg_plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "libavd/core/error.h"

namespace avd::eval {
namespace {
constexpr double kLeft = 56, kRight = 150, kTop = 28, kBottom = 42;  // the legend sits right

std::string F(double v) {
  char b[32];
  std::snprintf(b, sizeof(b), "%.1f", v);
  return b;
}

std::string Num(double v) {
  char b[32];
  std::snprintf(b, sizeof(b), "%g", v);
  return b;
}

std::vector<double> Ticks(double lo, double hi, bool log) {
  std::vector<double> t;
  if (log) {
    for (double p = std::floor(std::log10(lo)); p <= std::ceil(std::log10(hi)); ++p) {
      const double v = std::pow(10.0, p);
      if (v >= lo * 0.999 && v <= hi * 1.001) t.push_back(v);
    }
    return t;
  }
  const double raw = (hi - lo) / 6, p = std::pow(10.0, std::floor(std::log10(raw)));
  double step = 10 * p;
  for (double m : {1.0, 2.0, 5.0}) {
    if (m * p >= raw) {
      step = m * p;
      break;
    }
  }
  for (double v = std::ceil(lo / step) * step; v <= hi + step * 1e-9; v += step)
    t.push_back(std::abs(v) < step * 1e-9 ? 0.0 : v);
  return t;
}
}  // namespace

std::string XmlEscape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<')
      o += "&lt;";
    else if (c == '>')
      o += "&gt;";
    else if (c == '&')
      o += "&amp;";
    else if (c == '"')
      o += "&quot;";
    else
      o += c;
  }
  return o;
}

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  const double at = q * static_cast<double>(v.size() - 1);
  const size_t i = static_cast<size_t>(std::floor(at));
  const double f = at - static_cast<double>(i);
  return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}

SvgPlot::SvgPlot(int w, int h, std::string title, std::string x_label, std::string y_label)
    : w_(w), h_(h), title_(std::move(title)), xl_(std::move(x_label)), yl_(std::move(y_label)) {}

void SvgPlot::SetX(double lo, double hi, bool log_x) {
  if (!(hi > lo) || (log_x && lo <= 0)) {
    lo = log_x ? 0.01 : 0;
    hi = lo + 1;
  }
  x0_ = lo;
  x1_ = hi;
  log_x_ = log_x;
}

void SvgPlot::SetY(double lo, double hi) {
  if (!(hi > lo)) hi = lo + 1;
  y0_ = lo;
  y1_ = hi;
}

void SvgPlot::SetCategories(std::vector<std::string> names) {
  categories_ = std::move(names);
  SetX(-0.6, static_cast<double>(categories_.size()) - 0.4);
}

double SvgPlot::Px(double x) const {
  const double f = log_x_ ? (std::log10(x) - std::log10(x0_)) / (std::log10(x1_) - std::log10(x0_))
                          : (x - x0_) / (x1_ - x0_);
  return kLeft + f * (w_ - kLeft - kRight);
}

double SvgPlot::Py(double y) const {
  return h_ - kBottom - (y - y0_) / (y1_ - y0_) * (h_ - kTop - kBottom);
}

std::string SvgPlot::Shape(double px, double py, const std::string& c, char shape, double r,
                           bool hollow) const {
  const std::string paint =
      hollow ? "fill=\"none\" stroke=\"" + c + "\" stroke-width=\"1.5\"" : "fill=\"" + c + "\"";
  switch (shape) {
    case 's':
      return "<rect x=\"" + F(px - r) + "\" y=\"" + F(py - r) + "\" width=\"" + F(2 * r) +
             "\" height=\"" + F(2 * r) + "\" " + paint + "/>";
    case 'd':
      return "<path d=\"M" + F(px) + " " + F(py - r * 1.3) + "L" + F(px + r * 1.3) + " " + F(py) +
             "L" + F(px) + " " + F(py + r * 1.3) + "L" + F(px - r * 1.3) + " " + F(py) + "Z\" " +
             paint + "/>";
    case '^':
      return "<path d=\"M" + F(px) + " " + F(py - r * 1.3) + "L" + F(px + r * 1.2) + " " +
             F(py + r) + "L" + F(px - r * 1.2) + " " + F(py + r) + "Z\" " + paint + "/>";
    default:
      return "<circle cx=\"" + F(px) + "\" cy=\"" + F(py) + "\" r=\"" + F(r) + "\" " + paint + "/>";
  }
}

void SvgPlot::Point(double x, double y, const std::string& c, char shape, double r, bool hollow,
                    const std::string& tip) {
  if (!std::isfinite(x) || !std::isfinite(y) || (log_x_ && x <= 0)) return;
  const double px = Px(std::clamp(x, x0_, x1_));
  std::string s;
  if (y > y1_) {
    s = Shape(px, Py(y1_) + 4, c, '^', 3, false);
  } else if (y < y0_) {
    s = Shape(px, Py(y0_) - 4, c, 's', 2, false);
  } else {
    s = Shape(px, Py(y), c, shape, r, hollow);
  }
  if (!tip.empty()) s = "<g><title>" + XmlEscape(tip) + "</title>" + s + "</g>";
  body_ += s;
}

void SvgPlot::Line(const std::vector<double>& x, const std::vector<double>& y, const std::string& c,
                   bool dashed, double width) {
  std::string pts;
  for (size_t i = 0; i < x.size() && i < y.size(); ++i) {
    if (!std::isfinite(x[i]) || !std::isfinite(y[i]) || (log_x_ && x[i] <= 0)) continue;
    pts += F(Px(std::clamp(x[i], x0_, x1_))) + "," + F(Py(std::clamp(y[i], y0_, y1_))) + " ";
  }
  if (pts.empty()) return;
  body_ += "<polyline fill=\"none\" stroke=\"" + c + "\" stroke-width=\"" + F(width) + "\"" +
           (dashed ? " stroke-dasharray=\"5,3\"" : "") + " points=\"" + pts + "\"/>";
}

void SvgPlot::HLine(double y, const std::string& c, const std::string& label) {
  if (y < y0_ || y > y1_) return;
  body_ += "<line x1=\"" + F(kLeft) + "\" x2=\"" + F(w_ - kRight) + "\" y1=\"" + F(Py(y)) +
           "\" y2=\"" + F(Py(y)) + "\" stroke=\"" + c + "\" stroke-dasharray=\"4,3\"/>";
  body_ += "<text x=\"" + F(kLeft + 4) + "\" y=\"" + F(Py(y) - 3) + "\" font-size=\"10\" fill=\"" +
           c + "\">" + XmlEscape(label) + "</text>";
}

void SvgPlot::Box(double x, const std::vector<double>& v, const std::string& c) {
  if (v.empty()) return;
  const double q1 = Quantile(v, 0.25), q2 = Quantile(v, 0.5), q3 = Quantile(v, 0.75);
  const double lo = Quantile(v, 0.05), hi = Quantile(v, 0.95);
  const double px = Px(x), half = 0.3 * (Px(1) - Px(0));
  auto y = [&](double d) { return F(Py(std::clamp(d, y0_, y1_))); };
  body_ += "<line x1=\"" + F(px) + "\" x2=\"" + F(px) + "\" y1=\"" + y(lo) + "\" y2=\"" + y(hi) +
           "\" stroke=\"" + c + "\"/>";
  body_ += "<rect x=\"" + F(px - half) + "\" y=\"" + y(q3) + "\" width=\"" + F(2 * half) +
           "\" height=\"" +
           F(std::max(1.0, Py(std::clamp(q1, y0_, y1_)) - Py(std::clamp(q3, y0_, y1_)))) +
           "\" fill=\"" + c + "\" fill-opacity=\"0.35\" stroke=\"" + c + "\"/>";
  body_ += "<line x1=\"" + F(px - half) + "\" x2=\"" + F(px + half) + "\" y1=\"" + y(q2) +
           "\" y2=\"" + y(q2) + "\" stroke=\"#000\" stroke-width=\"2\"/>";
  body_ += "<text x=\"" + F(px) + "\" y=\"" + F(h_ - kBottom + 26) +
           "\" font-size=\"9\" text-anchor=\"middle\" fill=\"#555\">n=" + Num(double(v.size())) +
           "</text>";
}

void SvgPlot::Bar(double x, double width, double y, const std::string& c) {
  if (!std::isfinite(y)) return;
  const double l = Px(x - width / 2), r = Px(x + width / 2), top = Py(std::clamp(y, y0_, y1_));
  body_ += "<rect x=\"" + F(l) + "\" y=\"" + F(top) + "\" width=\"" + F(r - l) + "\" height=\"" +
           F(Py(std::max(y0_, 0.0)) - top) + "\" fill=\"" + c + "\"/>";
  char b[32];
  std::snprintf(b, sizeof(b), "%.1f", y);
  body_ += "<text x=\"" + F((l + r) / 2) + "\" y=\"" + F(top - 3) +
           "\" font-size=\"9\" text-anchor=\"middle\">" + b + "</text>";
}

void SvgPlot::Legend(const std::string& label, const std::string& c, char shape, bool hollow,
                     bool line, bool dashed) {
  const double y = kTop + 8 + 15.0 * static_cast<double>(legend_.size()), x = w_ - kRight + 12;
  std::string s = line ? "<line x1=\"" + F(x - 7) + "\" x2=\"" + F(x + 7) + "\" y1=\"" + F(y) +
                             "\" y2=\"" + F(y) + "\" stroke=\"" + c + "\" stroke-width=\"2\"" +
                             (dashed ? " stroke-dasharray=\"4,2\"" : "") + "/>"
                       : Shape(x, y, c, shape, 3.5, hollow);
  s += "<text x=\"" + F(x + 11) + "\" y=\"" + F(y + 4) + "\" font-size=\"10\">" + XmlEscape(label) +
       "</text>";
  legend_.push_back(s);
}

std::string SvgPlot::Svg(const std::string& id) const {
  std::string s =
      "<svg id=\"" + id + "\" class=\"plot\" xmlns=\"http://www.w3.org/2000/svg\" width=\"" +
      std::to_string(w_) + "\" height=\"" + std::to_string(h_) + "\" viewBox=\"0 0 " +
      std::to_string(w_) + " " + std::to_string(h_) + "\" font-family=\"sans-serif\" role=\"img\">";
  s += "<text x=\"" + F(kLeft) + "\" y=\"16\" font-size=\"13\" font-weight=\"bold\">" +
       XmlEscape(title_) + "</text>";
  const double l = kLeft, r = w_ - kRight, t = kTop, b = h_ - kBottom;
  s += "<rect x=\"" + F(l) + "\" y=\"" + F(t) + "\" width=\"" + F(r - l) + "\" height=\"" +
       F(b - t) + "\" fill=\"#fafafa\" stroke=\"#999\"/>";
  for (double v : Ticks(y0_, y1_, false)) {
    s += "<line x1=\"" + F(l) + "\" x2=\"" + F(r) + "\" y1=\"" + F(Py(v)) + "\" y2=\"" + F(Py(v)) +
         "\" stroke=\"#e4e4e4\"/><text x=\"" + F(l - 4) + "\" y=\"" + F(Py(v) + 3) +
         "\" font-size=\"10\" text-anchor=\"end\">" + Num(v) + "</text>";
  }
  if (categories_.empty()) {
    for (double v : Ticks(x0_, x1_, log_x_)) {
      s += "<line x1=\"" + F(Px(v)) + "\" x2=\"" + F(Px(v)) + "\" y1=\"" + F(t) + "\" y2=\"" +
           F(b) + "\" stroke=\"#e4e4e4\"/><text x=\"" + F(Px(v)) + "\" y=\"" + F(b + 13) +
           "\" font-size=\"10\" text-anchor=\"middle\">" + Num(v) + "</text>";
    }
  } else {
    for (size_t i = 0; i < categories_.size(); ++i) {
      s += "<text x=\"" + F(Px(static_cast<double>(i))) + "\" y=\"" + F(b + 13) +
           "\" font-size=\"10\" text-anchor=\"middle\">" + XmlEscape(categories_[i]) + "</text>";
    }
  }
  s += "<text x=\"" + F((l + r) / 2) + "\" y=\"" + F(h_ - 4.0) +
       "\" font-size=\"11\" text-anchor=\"middle\">" + XmlEscape(xl_) + "</text>";
  s += "<text transform=\"translate(13," + F((t + b) / 2) +
       ") rotate(-90)\" font-size=\"11\" text-anchor=\"middle\">" + XmlEscape(yl_) + "</text>";
  s += body_;
  for (const std::string& e : legend_) s += e;
  return s + "</svg>";
}

}  // namespace avd::eval
