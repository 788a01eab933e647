#include "libavd/augment/paste.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <opencv2/imgproc.hpp>

namespace avd::augment {
namespace {
constexpr double kPi = std::numbers::pi;

// The patch of one frame at the object's common size, its top-left cut inside the frame.
cv::Mat RgbaCrop(const cv::Mat& rgb, const cv::Mat& mask, cv::Rect box, int feather_px) {
  cv::Mat alpha;
  const cv::Mat m = mask(box) > 0;
  if (feather_px > 0) {
    cv::Mat dist;
    cv::distanceTransform(m, dist, cv::DIST_L2, 3);
    dist.convertTo(alpha, CV_8U, 255.0 / feather_px);  // saturates at 255 inside
  } else {
    alpha = m;
  }
  cv::Mat out(box.size(), CV_8UC4, cv::Scalar::all(0));
  const cv::Mat src = rgb(box);
  for (int y = 0; y < box.height; ++y) {
    const uint8_t* s = src.ptr<uint8_t>(y);
    const uint8_t* a = alpha.ptr<uint8_t>(y);
    uint8_t* o = out.ptr<uint8_t>(y);
    for (int x = 0; x < box.width; ++x, s += 3, o += 4) {
      if (a[x] == 0) continue;
      o[0] = s[0];
      o[1] = s[1];
      o[2] = s[2];
      o[3] = a[x];
    }
  }
  return out;
}

// The patch under the placement's exact map (bilinear) on a `size` patch whose top-left is the
// whole pixel at or above-left of `tl`: *at. The pixels outside the mask are zero, so the warped
// colours are premultiplied by the warped alpha: divided back. A hard alpha stays hard (>= 128).
cv::Mat WarpPatch(const cv::Mat& rgba, double scale, cv::Point2d tl, cv::Size size, bool hard,
                  cv::Point* at) {
  *at = cv::Point(static_cast<int>(std::floor(tl.x)), static_cast<int>(std::floor(tl.y)));
  const cv::Mat m = (cv::Mat_<double>(2, 3) << scale, 0, tl.x - at->x, 0, scale, tl.y - at->y);
  cv::Mat out;
  cv::warpAffine(rgba, out, m, size, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar::all(0));
  for (int y = 0; y < out.rows; ++y) {
    uint8_t* o = out.ptr<uint8_t>(y);
    for (int x = 0; x < out.cols; ++x, o += 4) {
      const unsigned a = o[3];
      if (a == 0) continue;
      for (int c = 0; c < 3; ++c)
        o[c] = static_cast<uint8_t>(std::min(255u, (o[c] * 255u + a / 2) / a));
      if (hard) o[3] = a >= 128 ? 255 : 0;
      if (o[3] == 0) o[0] = o[1] = o[2] = 0;
    }
  }
  return out;
}

double Blackman(double u) {  // u in [-1, 1]
  return 0.42 + 0.5 * std::cos(kPi * u) + 0.08 * std::cos(2 * kPi * u);
}
}  // namespace

dataset::PastedObject CutObject(const std::map<int, cv::Mat>& frames_rgb,
                                const std::map<int, cv::Mat>& masks, const Placement& where,
                                int frames_out, int feather_px, int label) {
  dataset::PastedObject o;
  o.label = label;
  // The frames that carry the object and land inside the sequence, and their common size.
  std::map<int, cv::Rect> boxes;
  cv::Size common(0, 0);
  for (const auto& [i, m] : masks) {
    const int to = i + where.shift_frames;
    if (to < 0 || to >= frames_out || !frames_rgb.count(i)) continue;
    const cv::Rect b = cv::boundingRect(m);
    if (b.empty()) continue;
    boxes.emplace(i, b);
    common.width = std::max(common.width, b.width);
    common.height = std::max(common.height, b.height);
  }
  if (boxes.empty()) return o;
  const int first = boxes.begin()->first, last = boxes.rbegin()->first;
  o.frame0 = first + where.shift_frames;
  const bool hard = feather_px <= 0;
  // Scaled patches get a pixel more each way: their top-left falls between pixels.
  const bool scaled = where.scale != 1.0;
  const int scaled_w =
      scaled ? static_cast<int>(std::ceil(common.width * where.scale)) + 1 : common.width;
  const int scaled_h =
      scaled ? static_cast<int>(std::ceil(common.height * where.scale)) + 1 : common.height;
  for (int i = first; i <= last; ++i) {
    const auto it = boxes.find(i);
    if (it == boxes.end()) {  // the object is hidden in this frame: an empty patch
      o.rgba.emplace_back(scaled_h, scaled_w, CV_8UC4, cv::Scalar::all(0));
      o.xy.push_back(o.xy.empty() ? cv::Point(0, 0) : o.xy.back());
      continue;
    }
    const cv::Mat& rgb = frames_rgb.at(i);
    cv::Rect box(it->second.tl(), common);
    box.x = std::clamp(box.x, 0, std::max(0, rgb.cols - common.width));
    box.y = std::clamp(box.y, 0, std::max(0, rgb.rows - common.height));
    box &= cv::Rect(0, 0, rgb.cols, rgb.rows);
    cv::Mat patch = RgbaCrop(rgb, masks.at(i), box, feather_px);
    if (patch.size() != common) {  // a frame smaller than the common box: pad
      cv::Mat padded(common, CV_8UC4, cv::Scalar::all(0));
      patch.copyTo(padded(cv::Rect(cv::Point(0, 0), patch.size())));
      patch = padded;
    }
    const cv::Point2d tl = where.Map(cv::Point2d(box.x, box.y));
    cv::Point at(static_cast<int>(std::lround(tl.x)), static_cast<int>(std::lround(tl.y)));
    if (scaled) patch = WarpPatch(patch, where.scale, tl, {scaled_w, scaled_h}, hard, &at);
    o.xy.push_back(at);
    o.rgba.push_back(patch);
  }
  return o;
}

SoundCut CutImpactSound(const std::vector<float>& audio, int64_t onset, int64_t limit, int rate,
                        double fade_in_s, double fade_out_s, double min_s, double max_s,
                        double decay_ratio) {
  SoundCut c;
  const int64_t n = static_cast<int64_t>(audio.size());
  limit = std::min(limit, n);
  const int64_t fade_in = std::max<int64_t>(1, std::llround(fade_in_s * rate));
  const int64_t fade_out = std::max<int64_t>(1, std::llround(fade_out_s * rate));
  c.first = std::max<int64_t>(0, onset - fade_in);
  if (onset < 0 || onset >= limit) return c;  // heard before the audio starts or after it ends
  // The background before the onset (45 ms, ending 5 ms before it).
  const int64_t bg_end = std::max<int64_t>(0, onset - rate / 200);
  const int64_t bg_begin = std::max<int64_t>(0, bg_end - 45 * rate / 1000);
  double bg = 0;
  for (int64_t i = bg_begin; i < bg_end; ++i) bg += double(audio[size_t(i)]) * audio[size_t(i)];
  const double bg_rms = bg_end > bg_begin ? std::sqrt(bg / double(bg_end - bg_begin)) : 0;
  // The decay: the first 5 ms window after min_s whose RMS is back under the bar.
  const int64_t win = std::max<int64_t>(1, rate / 200);
  int64_t end = std::min<int64_t>(limit, onset + std::llround(max_s * rate));
  const int64_t earliest = std::min<int64_t>(end, onset + std::llround(min_s * rate));
  double acc = 0;
  for (int64_t i = onset; i < end; ++i) {
    acc += double(audio[size_t(i)]) * audio[size_t(i)];
    if (i - win >= onset) acc -= double(audio[size_t(i - win)]) * audio[size_t(i - win)];
    if (i >= earliest && i - onset >= win &&
        std::sqrt(std::max(0.0, acc) / double(win)) < decay_ratio * bg_rms) {
      end = i + 1;
      break;
    }
  }
  c.samples.assign(audio.begin() + c.first, audio.begin() + end);
  const int64_t len = static_cast<int64_t>(c.samples.size());
  const int64_t lead = onset - c.first;  // samples of the fade-in before the onset
  for (int64_t i = 0; i < lead; ++i) {
    c.samples[size_t(i)] *= static_cast<float>(0.5 - 0.5 * std::cos(kPi * double(i) / lead));
  }
  const int64_t tail = std::min(fade_out, len - lead);
  for (int64_t k = 0; k < tail; ++k) {
    const int64_t i = len - 1 - k;
    c.samples[size_t(i)] *= static_cast<float>(0.5 - 0.5 * std::cos(kPi * double(k) / tail));
  }
  return c;
}

std::vector<float> FractionalDelay(const std::vector<float>& x, double frac, int half_taps) {
  const int64_t n = static_cast<int64_t>(x.size());
  const int64_t h = half_taps;
  std::vector<float> y(static_cast<size_t>(n + 2 * h), 0.0f);
  for (int64_t m = 0; m < n + 2 * h; ++m) {
    // y[m] = sum_j x[j] h(t), t = m - h - frac - j, |t| < h.
    const double centre = double(m - h) - frac;
    const int64_t j0 = std::max<int64_t>(0, static_cast<int64_t>(std::floor(centre)) - h + 1);
    const int64_t j1 = std::min<int64_t>(n - 1, static_cast<int64_t>(std::ceil(centre)) + h - 1);
    double acc = 0;
    for (int64_t j = j0; j <= j1; ++j) {
      const double t = centre - double(j);
      if (std::abs(t) >= double(h)) continue;
      const double sinc = t == 0 ? 1.0 : std::sin(kPi * t) / (kPi * t);
      acc += x[size_t(j)] * sinc * Blackman(t / double(h));
    }
    y[size_t(m)] = static_cast<float>(acc);
  }
  return y;
}

dataset::PastedSound PlaceSound(const SoundCut& cut, double position, int64_t samples) {
  dataset::PastedSound s;
  const double whole = std::round(position);
  std::vector<float> y;
  int64_t offset = 0;
  if (std::abs(position - whole) < 1e-6) {
    y = cut.samples;
    offset = static_cast<int64_t>(whole);
  } else {
    const double fl = std::floor(position);
    constexpr int kHalf = 16;
    y = FractionalDelay(cut.samples, position - fl, kHalf);
    offset = static_cast<int64_t>(fl) - kHalf;
  }
  // Cut to [0, samples).
  const int64_t begin = std::max<int64_t>(0, -offset);
  const int64_t end = std::min<int64_t>(static_cast<int64_t>(y.size()), samples - offset);
  if (end > begin) s.samples.assign(y.begin() + begin, y.begin() + end);
  s.offset = offset + begin;
  return s;
}

}  // namespace avd::augment
