#include "libavd/eval/strip.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <opencv2/imgproc.hpp>

#include "libavd/core/error.h"
#include "libavd/dataset/h5.h"

namespace avd::eval {
namespace {
using nlohmann::json;

constexpr int kTitleH = 22, kGap = 4, kBandH = 7, kHeightH = 64, kAudioH = 90, kTickH = 16,
              kLineH = 16, kPad = 8;
constexpr MarkKind kKinds[] = {MarkKind::kVideoPred, MarkKind::kVideoTrue, MarkKind::kAudioPred,
                               MarkKind::kAudioTrue, MarkKind::kOffset};
const cv::Scalar kInk(30, 30, 30), kGrey(170, 170, 170), kFaint(235, 235, 235),
    kMaskLine(0, 200, 0), kPre(200, 120, 0), kPost(0, 140, 255), kContact(0, 220, 255);

void Text(cv::Mat& img, const std::string& s, cv::Point at, double scale = 0.38,
          const cv::Scalar& color = kInk) {
  cv::putText(img, s, at, cv::FONT_HERSHEY_SIMPLEX, scale, color, 1, cv::LINE_AA);
}

// The crop window around the object over every shown frame: its masks' union, squared and
// widened 1.6 times, kept inside the frame; the whole frame when no mask is known.
cv::Rect CropWindow(const StripInput& in) {
  cv::Rect u;
  for (const cv::Mat& m : in.masks) {
    if (m.empty()) continue;
    std::vector<cv::Point> nz;
    cv::findNonZero(m, nz);
    if (nz.empty()) continue;
    const cv::Rect b = cv::boundingRect(nz);
    u = u.area() == 0 ? b : (u | b);
  }
  const cv::Size size = in.frames_rgb.front().size();
  if (u.area() == 0) return {0, 0, size.width, size.height};
  const int side = std::min({std::max({24, static_cast<int>(1.6 * std::max(u.width, u.height))}),
                             size.width, size.height});
  const int cx = u.x + u.width / 2, cy = u.y + u.height / 2;
  const int x = std::clamp(cx - side / 2, 0, size.width - side);
  const int y = std::clamp(cy - side / 2, 0, size.height - side);
  return {x, y, side, side};
}

// Least-squares polynomial (degree 2, or 1 with two points) of v against t; empty when fewer.
std::vector<double> Fit(const std::vector<double>& t, const std::vector<double>& v) {
  const int deg = t.size() >= 3 ? 2 : t.size() == 2 ? 1 : -1;
  if (deg < 0) return {};
  cv::Mat a(static_cast<int>(t.size()), deg + 1, CV_64F), b(static_cast<int>(t.size()), 1, CV_64F);
  for (int i = 0; i < a.rows; ++i) {
    for (int j = 0; j <= deg; ++j) a.at<double>(i, j) = std::pow(t[size_t(i)] - t.back(), j);
    b.at<double>(i) = v[size_t(i)];
  }
  cv::Mat c;
  if (!cv::solve(a, b, c, cv::DECOMP_SVD)) return {};
  std::vector<double> out(c.begin<double>(), c.end<double>());
  out.push_back(t.back());  // the fit's time origin, last
  return out;
}

double Eval(const std::vector<double>& c, double t) {
  double v = 0;
  for (size_t j = 0; j + 1 < c.size(); ++j) v += c[j] * std::pow(t - c.back(), static_cast<int>(j));
  return v;
}

// The pre and post fits of x and y, each over its points' time span.
struct Path {
  std::vector<double> x, y;
  double t0 = 0, t1 = 0;
  bool ok() const { return !x.empty() && !y.empty(); }
};

Path FitPath(const std::vector<cv::Point3d>& pts) {
  std::vector<double> t, x, y;
  for (const cv::Point3d& p : pts) {
    t.push_back(p.x);
    x.push_back(p.y);
    y.push_back(p.z);
  }
  Path p;
  if (t.size() < 2) return p;
  p.x = Fit(t, x);
  p.y = Fit(t, y);
  p.t0 = t.front();
  p.t1 = t.back();
  return p;
}

void DrawTiles(const StripInput& in, const Path& pre, const Path& post, cv::Mat& img, int top,
               const StripOptions& o) {
  const cv::Rect crop = CropWindow(in);
  const double scale = static_cast<double>(o.tile_px) / crop.width;
  auto to_tile = [&](double x, double y, int tx) {
    return cv::Point(tx + static_cast<int>(std::lround((x - crop.x) * scale)),
                     top + static_cast<int>(std::lround((y - crop.y) * scale)));
  };
  for (size_t i = 0; i < in.frames_rgb.size(); ++i) {
    const int tx = static_cast<int>(i) * o.tile_px;
    cv::Mat tile;
    cv::resize(in.frames_rgb[i](crop), tile, cv::Size(o.tile_px, o.tile_px), 0, 0, cv::INTER_AREA);
    cv::cvtColor(tile, tile, cv::COLOR_RGB2BGR);
    tile.copyTo(img(cv::Rect(tx, top, o.tile_px, o.tile_px)));
    if (i < in.masks.size() && !in.masks[i].empty()) {
      cv::Mat m;
      cv::resize(in.masks[i](crop) != 0, m, tile.size(), 0, 0, cv::INTER_NEAREST);
      std::vector<std::vector<cv::Point>> contours;
      cv::findContours(m, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE, cv::Point(tx, top));
      cv::drawContours(img, contours, -1, kMaskLine, 1, cv::LINE_AA);
    }
    for (const auto& [path, color] : {std::pair{&pre, kPre}, std::pair{&post, kPost}}) {
      if (!path->ok()) continue;
      std::vector<cv::Point> line;
      for (int s = 0; s <= 16; ++s) {
        const double t = path->t0 + (path->t1 - path->t0) * s / 16.0;
        line.push_back(to_tile(Eval(path->x, t), Eval(path->y, t), tx));
      }
      cv::Mat roi = img(cv::Rect(tx, top, o.tile_px, o.tile_px));
      for (cv::Point& p : line) p -= cv::Point(tx, top);
      cv::polylines(roi, line, false, color, 1, cv::LINE_AA);
    }
    const bool contact = static_cast<int>(i) == in.contact_e || static_cast<int>(i) == in.contact_s;
    if (contact) cv::rectangle(img, cv::Rect(tx, top, o.tile_px, o.tile_px), kContact, 2);
    char label[32];
    std::snprintf(label, sizeof(label), "#%d", i < in.frame_index.size() ? in.frame_index[i] : -1);
    Text(img, label, {tx + 3, top + o.tile_px - 4}, 0.35, cv::Scalar(255, 255, 255));
  }
}

// Nice tick step (1, 2, 5 x 10^n) for about `n` ticks over `span`.
double TickStep(double span, int n) {
  const double raw = span / n, p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (m * p >= raw) return m * p;
  }
  return 10 * p;
}

struct Axis {
  double t0 = 0, t1 = 0, px_per_s = 0;
  int x0 = 0, x1 = 0;
  int X(double t) const { return static_cast<int>(std::lround(x0 + (t - t0) * px_per_s)); }
};

Axis MakeAxis(const StripInput& in, int width, const StripOptions& o) {
  auto [lo, hi] = StripTimeSpan(in, o);
  if (lo > hi) lo = hi = 0;
  Axis a;
  a.t0 = lo - o.margin_s;
  a.t1 = hi + o.margin_s;
  a.x0 = kPad;
  a.x1 = width - kPad;
  a.px_per_s = (a.x1 - a.x0) / (a.t1 - a.t0);
  return a;
}

void DrawHeights(const StripInput& in, const Path& pre, const Path& post, const Axis& a,
                 cv::Mat& img, int top) {
  cv::rectangle(img, cv::Rect(a.x0, top, a.x1 - a.x0, kHeightH), kFaint, cv::FILLED);
  double lo = 1e300, hi = -1e300;
  for (const cv::Point3d& p : in.centroids) {
    if (p.x >= a.t0 && p.x <= a.t1) lo = std::min(lo, p.z), hi = std::max(hi, p.z);
  }
  Text(img, "object height (mask centroid)", {a.x0 + 4, top + 12}, 0.33, kGrey);
  if (lo > hi) return;
  const double pad = std::max(2.0, 0.15 * (hi - lo));
  lo -= pad;
  hi += pad;
  // Image rows grow downwards: the top of the panel is the smallest row, the highest point.
  auto y_of = [&](double row) {
    return top + static_cast<int>(std::lround((row - lo) / (hi - lo) * (kHeightH - 1)));
  };
  for (const auto& [path, color] : {std::pair{&pre, kPre}, std::pair{&post, kPost}}) {
    if (!path->ok()) continue;
    std::vector<cv::Point> line;
    for (int s = 0; s <= 32; ++s) {
      const double t = path->t0 + (path->t1 - path->t0) * s / 32.0;
      if (t >= a.t0 && t <= a.t1) line.push_back({a.X(t), y_of(Eval(path->y, t))});
    }
    cv::polylines(img, line, false, color, 1, cv::LINE_AA);
  }
  for (const cv::Point3d& p : in.centroids) {
    if (p.x >= a.t0 && p.x <= a.t1) cv::circle(img, {a.X(p.x), y_of(p.z)}, 2, kInk, cv::FILLED);
  }
}

void DrawAudio(const StripInput& in, const Axis& a, cv::Mat& img, int top) {
  cv::rectangle(img, cv::Rect(a.x0, top, a.x1 - a.x0, kAudioH), kFaint, cv::FILLED);
  const int mid = top + kAudioH / 2;
  if (in.audio.empty() || in.audio_rate <= 0) return;
  auto index = [&](double t) {
    return std::clamp<int64_t>(std::llround((t - in.audio_t0_s) * in.audio_rate), 0,
                               static_cast<int64_t>(in.audio.size()));
  };
  const int cols = a.x1 - a.x0;
  std::vector<float> lo(size_t(cols), 0), hi(size_t(cols), 0), peak(size_t(cols), 0);
  float top_abs = 1e-9f;
  for (int c = 0; c < cols; ++c) {
    const int64_t i0 = index(a.t0 + c / a.px_per_s), i1 = index(a.t0 + (c + 1) / a.px_per_s);
    for (int64_t i = i0; i < std::max(i1, i0 + 1) && i < int64_t(in.audio.size()); ++i) {
      const float v = in.audio[size_t(i)];
      lo[size_t(c)] = std::min(lo[size_t(c)], v);
      hi[size_t(c)] = std::max(hi[size_t(c)], v);
      peak[size_t(c)] = std::max(peak[size_t(c)], std::abs(v));
    }
    top_abs = std::max(top_abs, peak[size_t(c)]);
  }
  const double half = kAudioH / 2.0 - 2;
  std::vector<cv::Point> envelope;
  for (int c = 0; c < cols; ++c) {
    const int x = a.x0 + c;
    cv::line(img, {x, mid - int(std::lround(hi[size_t(c)] / top_abs * half))},
             {x, mid - int(std::lround(lo[size_t(c)] / top_abs * half))}, kGrey, 1);
    // The envelope: the peak |sample| over a 5-column window (about 1 ms at 200 ms a strip).
    float e = 0;
    for (int d = -2; d <= 2; ++d) e = std::max(e, peak[size_t(std::clamp(c + d, 0, cols - 1))]);
    envelope.push_back({x, mid - int(std::lround(e / top_abs * half))});
  }
  cv::polylines(img, envelope, false, kInk, 1, cv::LINE_AA);
  Text(img, "audio + envelope", {a.x0 + 4, top + 12}, 0.33, cv::Scalar(110, 110, 110));
}

void DrawTicks(const Axis& a, double t_ref, cv::Mat& img, int top, int bottom) {
  const double step = TickStep((a.t1 - a.t0) * 1e3, 8) / 1e3;
  for (double t = std::ceil((a.t0 - t_ref) / step) * step + t_ref; t <= a.t1; t += step) {
    const int x = a.X(t);
    cv::line(img, {x, top}, {x, bottom}, cv::Scalar(215, 215, 215), 1);
    char s[32];
    std::snprintf(s, sizeof(s), "%+.0f ms", (t - t_ref) * 1e3);
    Text(img, s, {x - 18, bottom + 12}, 0.32);
  }
}
uint32_t Crc32(const uint8_t* p, size_t n, uint32_t crc = 0) {
  static const auto kTable = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = c & 1 ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  crc = ~crc;
  for (size_t i = 0; i < n; ++i) crc = kTable[(crc ^ p[i]) & 0xFF] ^ (crc >> 8);
  return ~crc;
}

void Chunk(std::string* png, const char type[4], const uint8_t* data, size_t n) {
  const uint32_t len = static_cast<uint32_t>(n);
  const char be[4] = {char(len >> 24), char(len >> 16), char(len >> 8), char(len)};
  png->append(be, 4);
  const size_t at = png->size();
  png->append(type, 4);
  png->append(reinterpret_cast<const char*>(data), n);
  const uint32_t crc = Crc32(reinterpret_cast<const uint8_t*>(png->data() + at), n + 4);
  const char c[4] = {char(crc >> 24), char(crc >> 16), char(crc >> 8), char(crc)};
  png->append(c, 4);
}
}  // namespace

std::string EncodePng(const cv::Mat& bgr) {
  if (bgr.type() != CV_8UC3 || bgr.empty()) throw Error("eval.strip", "EncodePng: not 8-bit BGR");
  const size_t w = static_cast<size_t>(bgr.cols), row = 1 + 3 * w;
  thread_local std::vector<uint8_t> raw, z;  // one strip after another on each worker
  raw.resize(row * static_cast<size_t>(bgr.rows));
  for (int y = 0; y < bgr.rows; ++y) {
    uint8_t* d = raw.data() + row * static_cast<size_t>(y);
    d[0] = 1;  // Sub: each byte less the same channel of the pixel on its left
    cv::Mat rgb(1, bgr.cols, CV_8UC3, d + 1);
    cv::cvtColor(bgr.row(y), rgb, cv::COLOR_BGR2RGB);
    for (size_t i = 3 * w; i-- > 3;) d[1 + i] = static_cast<uint8_t>(d[1 + i] - d[1 + i - 3]);
  }
  const size_t n = dataset::h5::Deflate(raw.data(), raw.size(), 1, &z);
  std::string png("\x89PNG\r\n\x1a\n", 8);
  const uint32_t width = static_cast<uint32_t>(bgr.cols), height = static_cast<uint32_t>(bgr.rows);
  const uint8_t ihdr[13] = {uint8_t(width >> 24),
                            uint8_t(width >> 16),
                            uint8_t(width >> 8),
                            uint8_t(width),
                            uint8_t(height >> 24),
                            uint8_t(height >> 16),
                            uint8_t(height >> 8),
                            uint8_t(height),
                            8,  // bit depth
                            2,
                            0,
                            0,
                            0};  // RGB, deflate, adaptive, no interlace
  Chunk(&png, "IHDR", ihdr, sizeof(ihdr));
  Chunk(&png, "IDAT", z.data(), n);
  Chunk(&png, "IEND", nullptr, 0);
  return png;
}

std::pair<double, double> StripTimeSpan(const StripInput& in, const StripOptions& o) {
  double lo = 1e300, hi = -1e300;
  for (double t : in.frame_t_s) lo = std::min(lo, t), hi = std::max(hi, t);
  for (const StripMark& m : in.marks) lo = std::min(lo, m.t_s), hi = std::max(hi, m.t_s);
  // The axis never spans more than max_span_s (with its margins): a sound far from its contact
  // is cut.
  return {lo, std::min(hi, lo + o.max_span_s - 2 * o.margin_s)};
}

std::pair<double, double> StripAudioSpan(const StripInput& in, const StripOptions& o) {
  const auto [lo, hi] = StripTimeSpan(in, o);
  return {lo - 0.1, hi + 0.1};
}

const char* MarkName(MarkKind k) {
  switch (k) {
    case MarkKind::kVideoPred:
      return "t_video_pred";
    case MarkKind::kVideoTrue:
      return "t_video_true";
    case MarkKind::kAudioPred:
      return "t_audio_pred";
    case MarkKind::kAudioTrue:
      return "t_audio_true";
    case MarkKind::kOffset:
      return "t_offset";
  }
  return "";
}

cv::Scalar MarkColor(MarkKind k) {
  switch (k) {
    case MarkKind::kVideoPred:
      return {200, 80, 0};
    case MarkKind::kVideoTrue:
      return {255, 200, 110};
    case MarkKind::kAudioPred:
      return {0, 0, 220};
    case MarkKind::kAudioTrue:
      return {140, 140, 255};
    case MarkKind::kOffset:
      return {180, 0, 180};
  }
  return {};
}

json RenderStrip(const StripInput& in, cv::Mat* out, const StripOptions& o) {
  const int tiles = static_cast<int>(in.frames_rgb.size());
  const int width = std::max(o.min_width_px, tiles * o.tile_px);
  const int tiles_h = tiles > 0 ? o.tile_px + kGap : 0;
  const int ruler_top = kTitleH + tiles_h, height_top = ruler_top + 5 * kBandH + 2,
            audio_top = height_top + kHeightH + 2, ticks_bottom = audio_top + kAudioH,
            text_top = ticks_bottom + kTickH;
  const int total_h = text_top + kLineH * static_cast<int>(in.lines.size()) + 4;
  cv::Mat& img = *out;
  img.create(total_h, width, CV_8UC3);
  img.setTo(cv::Scalar(255, 255, 255));
  Text(img, in.title, {kPad, 15}, 0.45);
  std::vector<cv::Point3d> pre_pts, post_pts;
  for (const cv::Point3d& p : in.centroids) (p.x <= in.t_split_s ? pre_pts : post_pts).push_back(p);
  const Path pre = FitPath(pre_pts), post = FitPath(post_pts);
  if (tiles > 0) DrawTiles(in, pre, post, img, kTitleH, o);
  const Axis a = MakeAxis(in, width, o);
  double t_ref = a.t0 + o.margin_s;
  for (const StripMark& m : in.marks) {
    if (m.kind == MarkKind::kVideoTrue) t_ref = m.t_s;
  }
  for (const StripMark& m : in.marks) {
    if (m.kind == MarkKind::kVideoPred) t_ref = m.t_s;
  }
  DrawTicks(a, t_ref, img, ruler_top, ticks_bottom);
  DrawHeights(in, pre, post, a, img, height_top);
  DrawAudio(in, a, img, audio_top);
  json meta = {{"width", width}, {"height", total_h}};
  json bands = json::object();
  for (int b = 0; b < 5; ++b) bands[MarkName(kKinds[b])] = ruler_top + b * kBandH + kBandH / 2;
  meta["axis"] = {{"t0_s", a.t0},
                  {"px_per_s", a.px_per_s},
                  {"x0_px", a.x0},
                  {"t_ref_s", t_ref},
                  {"ruler_y_px", bands}};
  json marks = json::array();
  for (const StripMark& m : in.marks) {
    const int x = a.X(m.t_s);
    const bool drawn = m.t_s >= a.t0 && m.t_s <= a.t1;
    if (drawn) {
      const cv::Scalar c = MarkColor(m.kind);
      const int b = static_cast<int>(std::find(std::begin(kKinds), std::end(kKinds), m.kind) -
                                     std::begin(kKinds));
      cv::line(img, {x, height_top}, {x, ticks_bottom - 1}, c, 1);
      cv::rectangle(img, cv::Rect(x - 1, ruler_top + b * kBandH, 3, kBandH), c, cv::FILLED);
    }
    marks.push_back({{"name", MarkName(m.kind)}, {"t_s", m.t_s}, {"x_px", x}, {"drawn", drawn}});
  }
  meta["marks"] = marks;
  json frames = json::array();
  for (int i = 0; i < tiles; ++i) {
    frames.push_back({{"index", i < int(in.frame_index.size()) ? in.frame_index[size_t(i)] : -1},
                      {"t_s", i < int(in.frame_t_s.size()) ? in.frame_t_s[size_t(i)] : 0.0},
                      {"tile_x_px", i * o.tile_px}});
  }
  meta["frames"] = frames;
  for (size_t i = 0; i < in.lines.size(); ++i)
    Text(img, in.lines[i], {kPad, text_top + 12 + kLineH * static_cast<int>(i)});
  return meta;
}

}  // namespace avd::eval
