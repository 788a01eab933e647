// A small SVG plot (issue 16): axes with nice ticks, points, lines, boxes and bars, written as
// one inline <svg> element for the report page: no script, no external file, crisp at any zoom.
#pragma once

#include <string>
#include <vector>

namespace avd::eval {

class SvgPlot {
 public:
  SvgPlot(int width_px, int height_px, std::string title, std::string x_label, std::string y_label);
  // Data ranges; log_x: a base-10 axis (lo > 0).
  void SetX(double lo, double hi, bool log_x = false);
  void SetY(double lo, double hi);
  // Category labels along x instead of numbers: category i sits at x = i.
  void SetCategories(std::vector<std::string> names);

  // Shapes in data coordinates; colours are CSS ("#1f77b4"). shape: 'o' circle, 's' square,
  // 'd' diamond, '^' triangle; hollow: outline only. Points outside the y range are drawn at its
  // edge as a triangle pointing out.
  void Point(double x, double y, const std::string& color, char shape = 'o', double r_px = 2.5,
             bool hollow = false, const std::string& tip = "");
  void Line(const std::vector<double>& x, const std::vector<double>& y, const std::string& color,
            bool dashed = false, double width_px = 1.5);
  void HLine(double y, const std::string& color, const std::string& label);
  // A box plot at category x: quartiles, median, whiskers at p5 / p95, and n under it.
  void Box(double x, const std::vector<double>& values, const std::string& color);
  // A bar at x (category units) of `width` from 0 to y, with its value above.
  void Bar(double x, double width, double y, const std::string& color);
  void Legend(const std::string& label, const std::string& color, char shape = 'o',
              bool hollow = false, bool line = false, bool dashed = false);

  std::string Svg(const std::string& id) const;

 private:
  double Px(double x) const;
  double Py(double y) const;
  std::string Shape(double px, double py, const std::string& color, char shape, double r,
                    bool hollow) const;

  int w_, h_;
  std::string title_, xl_, yl_;
  double x0_ = 0, x1_ = 1, y0_ = 0, y1_ = 1;
  bool log_x_ = false;
  std::vector<std::string> categories_;
  std::string body_;
  std::vector<std::string> legend_;
};

// `s` as XML / HTML text or attribute value (& < > " escaped).
std::string XmlEscape(const std::string& s);

// Quantile q in [0, 1] of `v` (linear between order statistics); NaN for an empty vector.
double Quantile(std::vector<double> v, double q);

}  // namespace avd::eval
