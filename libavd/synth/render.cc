#include "libavd/synth/render.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <opencv2/imgproc.hpp>

#include "libavd/core/stats.h"
#include "libavd/synth/rng.h"

namespace avd::synth {
namespace {

const Eigen::Vector3d kLight = Eigen::Vector3d(0.4, -0.3, 0.87).normalized();

cv::Vec3d Mix(const cv::Vec3b& a, const cv::Vec3b& b, double t) {
  return cv::Vec3d(a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t);
}

// The object's surface pattern (a checker in its own frame), so optical flow sees it turn.
double Pattern(const Part& part, double texture_scale_m, const Eigen::Vector3d& p) {
  switch (part.shape) {
    case Shape::kSphere: {
      const double r = part.size_m.x();
      const double lon = std::atan2(p.y(), p.x()) + kPi;
      const double lat = std::acos(std::clamp(p.z() / r, -1.0, 1.0));
      return ((static_cast<int>(lon / (2 * kPi) * 8) + static_cast<int>(lat / kPi * 4)) & 1) ? 1.0
                                                                                             : 0.0;
    }
    case Shape::kBox:
    case Shape::kCylinder: {
      const double c = texture_scale_m;
      const int k = static_cast<int>(std::floor(p.x() / c)) +
                    static_cast<int>(std::floor(p.y() / c)) +
                    static_cast<int>(std::floor(p.z() / c));
      return (k & 1) ? 1.0 : 0.0;
    }
  }
  return 0.0;
}

}  // namespace

bool IntersectPart(const Part& obj, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                   double* s_out, Eigen::Vector3d* p_out, Eigen::Vector3d* n_out) {
  switch (obj.shape) {
    case Shape::kSphere: {
      const double r = obj.size_m.x();
      const double b = o.dot(d);
      const double c = o.squaredNorm() - r * r;
      const double disc = b * b - c;  // d is unit length
      if (disc < 0) return false;
      const double s = -b - std::sqrt(disc);
      if (s <= 0) return false;
      *s_out = s;
      *p_out = o + s * d;
      *n_out = *p_out / r;
      return true;
    }
    case Shape::kBox: {
      double t_near = -std::numeric_limits<double>::infinity();
      double t_far = std::numeric_limits<double>::infinity();
      int axis = 0;
      double sign = 1;
      for (int i = 0; i < 3; ++i) {
        const double h = 0.5 * obj.size_m[i];
        if (std::abs(d[i]) < 1e-12) {
          if (std::abs(o[i]) > h) return false;
          continue;
        }
        double t1 = (-h - o[i]) / d[i], t2 = (h - o[i]) / d[i];
        double sg = -1;
        if (t1 > t2) {
          std::swap(t1, t2);
          sg = 1;
        }
        if (t1 > t_near) {
          t_near = t1;
          axis = i;
          sign = sg;
        }
        t_far = std::min(t_far, t2);
      }
      if (t_near > t_far || t_near <= 0) return false;
      *s_out = t_near;
      *p_out = o + t_near * d;
      *n_out = Eigen::Vector3d::Zero();
      (*n_out)[axis] = sign;
      return true;
    }
    case Shape::kCylinder: {
      const double r = obj.size_m.x();
      const double hh = 0.5 * obj.size_m.z();
      double best = std::numeric_limits<double>::infinity();
      Eigen::Vector3d bn;
      const double a = d.x() * d.x() + d.y() * d.y();
      if (a > 1e-12) {
        const double b = o.x() * d.x() + o.y() * d.y();
        const double c = o.x() * o.x() + o.y() * o.y() - r * r;
        const double disc = b * b - a * c;
        if (disc >= 0) {
          const double s = (-b - std::sqrt(disc)) / a;
          const double z = o.z() + s * d.z();
          if (s > 0 && std::abs(z) <= hh) {
            best = s;
            bn = Eigen::Vector3d((o.x() + s * d.x()) / r, (o.y() + s * d.y()) / r, 0);
          }
        }
      }
      if (std::abs(d.z()) > 1e-12) {
        for (double cap : {-hh, hh}) {
          const double s = (cap - o.z()) / d.z();
          if (s <= 0 || s >= best) continue;
          const double x = o.x() + s * d.x(), y = o.y() + s * d.y();
          if (x * x + y * y <= r * r) {
            best = s;
            bn = Eigen::Vector3d(0, 0, cap > 0 ? 1 : -1);
          }
        }
      }
      if (!std::isfinite(best)) return false;
      *s_out = best;
      *p_out = o + best * d;
      *n_out = bn;
      return true;
    }
  }
  return false;
}

bool IntersectObject(const ObjectSpec& obj, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                     double* s_out, Eigen::Vector3d* p_out, Eigen::Vector3d* n_out, int* part_out) {
  bool hit = false;
  for (size_t i = 0; i < obj.parts.size(); ++i) {
    const Part& part = obj.parts[i];
    double s;
    Eigen::Vector3d p, n;
    if (!IntersectPart(part, o - part.offset_m, d, &s, &p, &n) || (hit && s >= *s_out)) continue;
    hit = true;
    *s_out = s;
    *p_out = p;  // in the part's frame
    *n_out = n;
    if (part_out) *part_out = static_cast<int>(i);
  }
  return hit;
}

double CastStatic(const std::vector<Anchor>& anchors, double ground_z, const Eigen::Vector3d& o,
                  const Eigen::Vector3d& d, int* what, double far_range_m) {
  double best = std::numeric_limits<double>::infinity();
  *what = 0;
  if (d.z() < -1e-12) {
    const double s = (ground_z - o.z()) / d.z();
    if (s > 0) {
      best = s;
      *what = 1;
    }
  }
  for (const Anchor& a : anchors) {
    const Marker& m = a.marker;
    const double denom = d.dot(m.normal);
    if (std::abs(denom) < 1e-12) continue;
    const double s = (m.center_m - o).dot(m.normal) / denom;
    if (s <= 0 || s >= best) continue;
    const Eigen::Vector3d p = o + s * d - m.center_m;
    const Eigen::Vector3d across = Eigen::Vector3d(0, 0, 1).cross(m.normal);
    if (std::abs(p.dot(across)) <= 0.5 * m.width_m && std::abs(p.z()) <= 0.5 * m.height_m) {
      best = s;
      *what = 2;
    }
  }
  const double dh = std::hypot(d.x(), d.y());
  if (dh > 1e-9) {
    const double s = far_range_m / dh;  // a ring of trees around the rig
    if (s < best) {
      best = s;
      *what = 3;
    }
  }
  return best;
}

FrameRenderer::FrameRenderer(const ClipPlan& clip, const std::vector<Anchor>& anchors,
                             const Rig& rig, bool sensor_noise)
    : clip_(clip), noise_(sensor_noise) {
  if (clip.takes.empty())
    own_ = Take{clip.object, clip.material, clip.anchor, clip.trajectory,
                std::numeric_limits<double>::infinity()};
  const Camera& cam = clip.camera;
  background_.create(cam.height, cam.width, CV_8UC3);
  const uint64_t seed = clip.texture_seed;
  for (int y = 0; y < cam.height; ++y) {
    auto* row = background_.ptr<cv::Vec3b>(y);
    for (int x = 0; x < cam.width; ++x) {
      const Eigen::Vector3d d = cam.Ray(x, y).normalized();
      int what = 0;
      const double s = CastStatic(anchors, rig.ground_z(), cam.center_w, d, &what);
      cv::Vec3d c;
      if (what == 1) {
        const Eigen::Vector3d p = cam.center_w + s * d;
        // Grass and earth: a large-scale mix, then detail down to centimetres (what a zoomed
        // telescope view resolves at 65 m).
        const double mix = Fbm(p.x(), p.y(), 3.0, 3, seed);
        const double detail = Fbm(p.x(), p.y(), 0.25, 4, seed + 7);
        const double fine = ValueNoise(p.x() / 0.012, p.y() / 0.012, seed + 11);
        c = Mix(cv::Vec3b(45, 120, 70), cv::Vec3b(70, 100, 125),
                std::clamp(mix * 1.6 - 0.3, 0.0, 1.0));
        c *= 0.65 + 0.5 * detail + 0.15 * (fine - 0.5);
      } else if (what == 2) {
        const Eigen::Vector3d p = cam.center_w + s * d;
        const double stripe = std::fmod(std::abs(p.z() * 4.0 + p.x() * 0.0 + p.y() * 2.0), 1.0);
        c = stripe < 0.5 ? cv::Vec3d(235, 235, 235) : cv::Vec3d(30, 120, 240);
      } else if (what == 3) {
        const Eigen::Vector3d p = cam.center_w + s * d;
        const double az = std::atan2(p.y(), p.x());
        const double top = rig.ground_z() + 6.0 + 6.0 * Fbm(az * 150.0, 0.0, 8.0, 3, seed + 3);
        if (p.z() < top) {
          const double leaf = Fbm(az * 150.0, p.z(), 0.8, 3, seed + 5);
          c = cv::Vec3d(30, 70, 40) * (0.6 + 0.8 * leaf);
        } else {
          const double elev = std::atan2(d.z(), std::hypot(d.x(), d.y()));
          const double cloud = Fbm(az * 40.0, elev * 40.0, 2.0, 3, seed + 9);
          c = Mix(cv::Vec3b(235, 215, 195), cv::Vec3b(250, 245, 240),
                  std::clamp(cloud * 1.4 - 0.3, 0.0, 1.0));
        }
      } else {
        c = cv::Vec3d(235, 215, 195);
      }
      row[x] = cv::Vec3b(cv::saturate_cast<uchar>(c[0]), cv::saturate_cast<uchar>(c[1]),
                         cv::saturate_cast<uchar>(c[2]));
    }
  }
  if (noise_ && clip.noise_sigma > 0) {
    Rng rng(clip.noise_seed);
    noise_plus_.create(cam.height + 32, cam.width + 32, CV_8UC3);
    noise_minus_.create(cam.height + 32, cam.width + 32, CV_8UC3);
    for (int y = 0; y < noise_plus_.rows; ++y) {
      auto* plus = noise_plus_.ptr<uint8_t>(y);
      auto* minus = noise_minus_.ptr<uint8_t>(y);
      for (int x = 0; x < noise_plus_.cols * 3; ++x) {
        const long v = std::clamp(std::lround(rng.Normal(0.0, clip.noise_sigma)), -100L, 100L);
        plus[x] = static_cast<uint8_t>(std::max(v, 0L));
        minus[x] = static_cast<uint8_t>(std::max(-v, 0L));
      }
    }
  }
}

const Take* FrameRenderer::TakeAt(double t_s) const {
  if (clip_.takes.empty()) return &own_;
  // The last throw released by then (takes are sorted; one is taken away at least 0.14 s
  // before the next is let go, more than the 0.05 s either side looked at here).
  auto it = std::upper_bound(clip_.takes.begin(), clip_.takes.end(), t_s + 0.05,
                             [](double t, const Take& k) { return t < k.trajectory.release_s(); });
  if (it == clip_.takes.begin()) return nullptr;
  --it;
  return t_s - 0.05 < it->t_end_s ? &*it : nullptr;
}

int FrameRenderer::BlurSamples(const Take& take, double t_mid_s) const {
  // Enough instants that consecutive ones lie under a pixel apart, for the flight and the spin.
  const Camera& cam = clip_.camera;
  const double half = 0.5 * clip_.exposure_s + 0.5 * clip_.readout_s;
  Eigen::Vector2d a, b;
  const Pose p0 = take.trajectory.At(t_mid_s - half);
  const Pose p1 = take.trajectory.At(t_mid_s + half);
  if (!cam.Project(p0.center, &a) || !cam.Project(p1.center, &b)) return 4;
  const double z = std::max(0.1, cam.ToCamera(p0.center).z());
  const double radius_px = BoundingRadius(*take.object) * cam.fx / z;
  const Eigen::AngleAxisd turn(p1.rotation * p0.rotation.transpose());
  const double spin_px = std::abs(turn.angle()) * radius_px;
  return std::clamp(static_cast<int>(std::ceil((a - b).norm() + spin_px)) + 2, 3, 24);
}

namespace {
// The pixels the object's bounding sphere covers over [t_mid - half_span, t_mid + half_span]
// (the exposure and the rolling readout), in the frame; empty when it is not in view.
cv::Rect ExposureRoi(const Camera& cam, const Take& take, double t_mid_s, double half_span) {
  const double radius = BoundingRadius(*take.object);
  double u0 = 1e30, v0 = 1e30, u1 = -1e30, v1 = -1e30;
  for (int k = 0; k <= 8; ++k) {
    const double t = t_mid_s - half_span + 2 * half_span * k / 8.0;
    if (!take.Present(t)) continue;
    const Pose p = take.trajectory.At(t);
    const Eigen::Vector3d pc = cam.ToCamera(p.center);
    if (pc.z() <= radius) continue;
    Eigen::Vector2d uv;
    cam.Project(p.center, &uv);
    const double r_px = cam.fx * radius / (pc.z() - radius) + 2;
    u0 = std::min(u0, uv.x() - r_px);
    u1 = std::max(u1, uv.x() + r_px);
    v0 = std::min(v0, uv.y() - r_px);
    v1 = std::max(v1, uv.y() + r_px);
  }
  if (u0 > u1) return {};
  const cv::Rect frame(0, 0, cam.width, cam.height);
  return cv::Rect(
             cv::Point(static_cast<int>(std::floor(u0)), static_cast<int>(std::floor(v0))),
             cv::Point(static_cast<int>(std::ceil(u1)) + 1, static_cast<int>(std::ceil(v1)) + 1)) &
         frame;
}

// The ray through pixel (x, y) against the object at each sub-exposure pose: the summed shaded
// colour of the hits (checker texture, Lambert light), their count in `hits`.
cv::Vec3d ShadeRay(const ObjectSpec& obj, const Camera& cam, const std::vector<Pose>& poses,
                   const std::vector<bool>& present, int x, int y, int* hits) {
  const Eigen::Vector3d d = cam.Ray(x, y).normalized();
  cv::Vec3d sum(0, 0, 0);
  for (size_t si = 0; si < poses.size(); ++si) {
    if (!present[si]) continue;
    const Pose& p = poses[si];
    // A squashed pose: the ray mapped back through the squash (about the ground plane) meets
    // the rigid shape where the squashed one is (an affine map keeps it a ray; unit length
    // again for the intersections).
    Eigen::Vector3d o_w = cam.center_w, d_w = d;
    if (p.squash != 1.0) {
      o_w.z() = p.ground_z_m + (o_w.z() - p.ground_z_m) / p.squash;
      d_w.z() /= p.squash;
      d_w.normalize();
    }
    const Eigen::Vector3d o_l = p.rotation.transpose() * (o_w - p.center);
    const Eigen::Vector3d d_l = p.rotation.transpose() * d_w;
    double s_hit;
    Eigen::Vector3d ph, nh;
    int part = 0;
    if (!IntersectObject(obj, o_l, d_l, &s_hit, &ph, &nh, &part)) continue;
    ++*hits;
    Eigen::Vector3d n_w = p.rotation * nh;
    if (p.squash != 1.0) n_w = Eigen::Vector3d(n_w.x(), n_w.y(), n_w.z() / p.squash).normalized();
    const double shade = 0.4 + 0.6 * std::max(0.0, n_w.dot(kLight));
    // The checker runs on across the parts (each is drawn in the object's frame).
    const Part& pt = obj.parts[static_cast<size_t>(part)];
    const double pattern = pt.shape == Shape::kSphere
                               ? Pattern(pt, obj.texture_scale_m, ph)
                               : Pattern(pt, obj.texture_scale_m, ph + pt.offset_m);
    sum += Mix(obj.color_a, obj.color_b, pattern) * shade;
  }
  return sum;
}

// What the sensor integrates: the object where it was and the background where it was not.
void Composite(const cv::Rect& roi, const cv::Mat& coverage, const cv::Mat& color, cv::Mat* img) {
  for (int y = 0; y < roi.height; ++y) {
    auto* px = img->ptr<cv::Vec3b>(roi.y + y) + roi.x;
    const auto* cov = coverage.ptr<float>(y);
    const auto* col = color.ptr<cv::Vec3d>(y);
    for (int x = 0; x < roi.width; ++x) {
      if (cov[x] <= 0) continue;
      for (int c = 0; c < 3; ++c)
        px[x][c] = cv::saturate_cast<uchar>(px[x][c] * (1.0 - cov[x]) + col[x][c]);
    }
  }
}
}  // namespace

void FrameRenderer::RenderObject(double t_mid_s, RenderedFrame* out, int samples, double exposure_s,
                                 double readout_s) const {
  const Camera& cam = clip_.camera;
  const Take* take = TakeAt(t_mid_s);
  const cv::Rect roi = take == nullptr
                           ? cv::Rect()
                           : ExposureRoi(cam, *take, t_mid_s, 0.5 * exposure_s + 0.5 * readout_s);
  out->roi = roi;
  if (roi.empty()) {
    out->coverage.release();
    return;
  }
  out->coverage = cv::Mat::zeros(roi.height, roi.width, CV_32F);
  cv::Mat color = cv::Mat::zeros(roi.height, roi.width, CV_64FC3);
  std::vector<Pose> poses(static_cast<size_t>(samples));
  std::vector<bool> present;
  for (int y = roi.y; y < roi.y + roi.height; ++y) {
    // Row time: a rolling shutter reads row y later than the centre row by this much.
    const double row_dt = readout_s * (static_cast<double>(y) - 0.5 * cam.height) / cam.height;
    present.assign(static_cast<size_t>(samples), true);
    for (int s = 0; s < samples; ++s) {
      const double t = t_mid_s + row_dt + exposure_s * ((s + 0.5) / samples - 0.5);
      poses[static_cast<size_t>(s)] = take->trajectory.At(t);
      present[static_cast<size_t>(s)] = take->Present(t);
    }
    auto* cov = out->coverage.ptr<float>(y - roi.y);
    auto* col = color.ptr<cv::Vec3d>(y - roi.y);
    for (int x = roi.x; x < roi.x + roi.width; ++x) {
      int hits = 0;
      const cv::Vec3d sum = ShadeRay(*take->object, cam, poses, present, x, y, &hits);
      cov[x - roi.x] = static_cast<float>(hits) / samples;
      col[x - roi.x] = sum / samples;
    }
  }
  Composite(roi, out->coverage, color, &out->bgr);
}

void FrameRenderer::DrawDistractor(double t, cv::Mat* img) const {
  if (clip_.visual == VisualDistractor::kNone) return;
  const int w = img->cols, h = img->rows;
  const double band0 = clip_.visual_side < 0 ? 0.03 * w : 0.72 * w;
  const double band1 = clip_.visual_side < 0 ? 0.28 * w : 0.97 * w;
  if (clip_.visual == VisualDistractor::kWalker) {
    // A person walking through the side of the view: a silhouette with swinging legs.
    const double frac = std::fmod(clip_.visual_phase + t / (2.0 * clip_.duration_s), 1.0);
    const double x = band0 + (band1 - band0) * (frac < 0.5 ? 2 * frac : 2 - 2 * frac);
    const double height = clip_.visual_scale * h;
    const double feet = 0.85 * h;
    const double hip = feet - 0.48 * height;
    const double swing = 0.45 * std::sin(2 * kPi * 1.8 * t + clip_.visual_phase * 6);
    const cv::Scalar color(55, 50, 48);
    const int thick = std::max(2, static_cast<int>(height / 12));
    auto pt = [](double px, double py) {
      return cv::Point(static_cast<int>(px * 16), static_cast<int>(py * 16));
    };
    for (double sgn : {1.0, -1.0}) {
      cv::line(*img, pt(x, hip), pt(x + sgn * std::sin(swing) * 0.48 * height, feet), color, thick,
               cv::LINE_AA, 4);
      cv::line(*img, pt(x, hip - 0.30 * height),
               pt(x - sgn * std::sin(swing) * 0.3 * height, hip - 0.05 * height), color,
               std::max(1, thick * 2 / 3), cv::LINE_AA, 4);
    }
    cv::ellipse(*img, pt(x, hip - 0.17 * height),
                cv::Size(static_cast<int>(height * 0.09 * 16), static_cast<int>(height * 0.2 * 16)),
                0, 0, 360, color, cv::FILLED, cv::LINE_AA, 4);
    cv::circle(*img, pt(x, hip - 0.44 * height), static_cast<int>(height * 0.07 * 16),
               cv::Scalar(80, 95, 140), cv::FILLED, cv::LINE_AA, 4);
  } else {
    // A branch hanging into the top of the view, swaying in the wind.
    const double px = 0.5 * (band0 + band1);
    const double len = 0.5 * h;
    const double angle =
        0.25 * clip_.visual_side + 0.12 * std::sin(2 * kPi * 0.9 * t + clip_.visual_phase * 6);
    auto at = [&](double f) {
      return cv::Point2d(px + std::sin(angle) * len * f, -0.05 * h + std::cos(angle) * len * f);
    };
    auto pt = [](const cv::Point2d& p) {
      return cv::Point(static_cast<int>(p.x * 16), static_cast<int>(p.y * 16));
    };
    cv::line(*img, pt(at(0)), pt(at(1)), cv::Scalar(40, 60, 80), std::max(3, h / 90), cv::LINE_AA,
             4);
    for (int k = 1; k <= 6; ++k) {
      const cv::Point2d c = at(k / 6.5);
      const double side = (k % 2) ? 1 : -1;
      cv::ellipse(*img, pt(c + cv::Point2d(side * 0.04 * h, 0)),
                  cv::Size(static_cast<int>(0.05 * h * 16), static_cast<int>(0.022 * h * 16)),
                  (angle * 180 / kPi) + side * 30, 0, 360, cv::Scalar(40, 120 + 10 * k, 60),
                  cv::FILLED, cv::LINE_AA, 4);
    }
  }
}

RenderedFrame FrameRenderer::Render(size_t index) const {
  RenderedFrame out;
  const double t = clip_.FramePts(index);
  out.bgr = background_.clone();
  DrawDistractor(t, &out.bgr);
  const Take* take = TakeAt(t);
  RenderObject(t, &out, take == nullptr ? 1 : BlurSamples(*take, t), clip_.exposure_s,
               clip_.readout_s);
  if (!noise_plus_.empty()) {
    // Each frame reads the noise at its own offset: fresh noise at the cost of two adds.
    const uint64_t h = (clip_.noise_seed + index * 0x9E3779B97F4A7C15ULL) * 0xBF58476D1CE4E5B9ULL;
    const int ox = static_cast<int>((h >> 20) % 32), oy = static_cast<int>((h >> 40) % 32);
    const cv::Rect window(ox, oy, out.bgr.cols, out.bgr.rows);
    cv::add(out.bgr, noise_plus_(window), out.bgr);
    cv::subtract(out.bgr, noise_minus_(window), out.bgr);
  }
  return out;
}

RenderedFrame FrameRenderer::RenderObjectAt(double t_s) const {
  RenderedFrame out;
  out.bgr = background_.clone();
  RenderObject(t_s, &out, 1, /*exposure_s=*/0.0, /*readout_s=*/0.0);
  return out;
}

}  // namespace avd::synth
