#include "libavd/synth/physics.h"

#include <cmath>
#include <limits>
#include <numbers>

namespace avd::synth {
namespace {

Eigen::Matrix3d Rotate(const Eigen::Vector3d& spin, double dt, const Eigen::Matrix3d& r0) {
  const double angle = spin.norm() * dt;
  if (angle == 0.0) return r0;
  return Eigen::AngleAxisd(angle, spin.normalized()).toRotationMatrix() * r0;
}

const Eigen::Vector3d kG(0, 0, -kGravity_m_s2);

// Vector from a part's centre to its lowest point.
Eigen::Vector3d PartLowestPoint(const Part& o, const Eigen::Matrix3d& r) {
  switch (o.shape) {
    case Shape::kSphere:
      return Eigen::Vector3d(0, 0, -o.size_m.x());
    case Shape::kBox: {
      Eigen::Vector3d off = Eigen::Vector3d::Zero();
      for (int i = 0; i < 3; ++i) {
        const double half = 0.5 * o.size_m[i];
        off += (r(2, i) > 0 ? -half : half) * r.col(i);
      }
      return off;
    }
    case Shape::kCylinder: {
      const Eigen::Vector3d a = r.col(2);
      const double half_h = 0.5 * o.size_m.z();
      Eigen::Vector3d rim_side = (a.z() > 0 ? -half_h : half_h) * a;
      Eigen::Vector3d radial = Eigen::Vector3d(0, 0, -1) + a.z() * a;  // -z, minus its part along a
      if (radial.norm() < 1e-9) return rim_side;                       // standing on a cap
      return rim_side + o.size_m.x() * radial.normalized();
    }
  }
  return Eigen::Vector3d::Zero();
}

}  // namespace

Eigen::Vector3d LowestPointOffset(const ObjectSpec& o, const Eigen::Matrix3d& r) {
  Eigen::Vector3d lowest = Eigen::Vector3d::Zero();
  double lowest_z = std::numeric_limits<double>::infinity();
  for (const Part& p : o.parts) {
    const Eigen::Vector3d off = r * p.offset_m + PartLowestPoint(p, r);
    if (off.z() < lowest_z) {
      lowest_z = off.z();
      lowest = off;
    }
  }
  return lowest;
}

// A soft contact at tc: on the ground for contact_s, the centre's dip what a spring of that
// half-period takes to turn the mean of the speeds in and out, v·τ/π; it leaves at tc + τ.
Trajectory::Segment Trajectory::ContactSegment(const TrajectoryParams& p, double tc,
                                               const Eigen::Vector3d& c,
                                               const Eigen::Vector3d& v_in,
                                               const Eigen::Matrix3d& r,
                                               const Eigen::Vector3d& spin, double mean_speed) {
  Segment on;
  on.t0 = tc;
  on.c0 = c;
  on.v0 = Eigen::Vector3d(v_in.x(), v_in.y(), 0);
  on.r0 = r;
  on.spin = spin;
  on.contact = true;
  on.contact_s = p.contact_s;
  on.squash_m = mean_speed * p.contact_s / std::numbers::pi;
  on.height_m = std::max(1e-3, c.z() - p.ground_z_m);
  return on;
}

Trajectory Trajectory::Plan(const TrajectoryParams& p) {
  Trajectory t;
  t.ground_z_m_ = p.ground_z_m;
  const ObjectSpec& obj = *p.object;
  // Before the first contact: one parabola through the contact, valid back to any time.
  Segment pre;
  pre.t0 = p.t_first_contact_s;
  pre.r0 = p.rotation_at_contact;
  pre.c0 = p.first_contact_point - LowestPointOffset(obj, pre.r0);
  pre.v0 = p.velocity_in;
  pre.spin = p.spin_in;  // evaluated relative to the contact time, backwards and forwards
  t.segments_.push_back(pre);
  // Released at rest vertically: the apex of the parabola through the contact.
  t.release_s_ = p.t_first_contact_s - std::max(0.0, -p.velocity_in.z()) / kGravity_m_s2;

  Eigen::Vector3d c = pre.c0;
  Eigen::Vector3d v_in = p.velocity_in;
  Eigen::Matrix3d r = pre.r0;
  Eigen::Vector3d spin = p.spin_in;
  double tc = p.t_first_contact_s;
  const double br = BoundingRadius(obj);
  for (int bounce = 0; bounce < 32 && tc < p.t_end_s; ++bounce) {
    Contact k;
    k.t_s = tc;
    k.center_m = c;
    k.point_m = c + LowestPointOffset(obj, r);
    // The centre's fall speed. A lopsided object can swing a part down onto the ground while its
    // centre still rises: that contact has no fall speed (it makes no sound and the object comes
    // to rest), not a negative one (whose sound level was NaN).
    k.impact_speed_m_s = std::max(0.0, -v_in.z());
    const double out = p.restitution * k.impact_speed_m_s;
    if (p.contact_s > 0 && k.impact_speed_m_s > 0) {
      t.segments_.push_back(
          ContactSegment(p, tc, c, v_in, r, spin, 0.5 * (k.impact_speed_m_s + out)));
      c += t.segments_.back().v0 * p.contact_s;
      r = Rotate(spin, p.contact_s, r);
      tc += p.contact_s;
    }
    Segment s;
    s.t0 = tc;
    s.c0 = c;
    s.r0 = r;
    if (out < p.rest_speed_m_s) {
      k.out_speed_m_s = 0;
      t.contacts_.push_back(k);
      s.resting = true;
      s.v0.setZero();
      s.spin.setZero();
      t.segments_.push_back(s);
      break;
    }
    k.out_speed_m_s = out;
    t.contacts_.push_back(k);
    s.v0 = Eigen::Vector3d(p.tangential_keep * v_in.x(), p.tangential_keep * v_in.y(), out);
    // Friction turns some of the sliding into rolling about the horizontal axis across the motion.
    const Eigen::Vector3d v_h(v_in.x(), v_in.y(), 0);
    s.spin = 0.5 * spin + 0.3 * Eigen::Vector3d(0, 0, 1).cross(v_h) / std::max(br, 0.02);
    t.segments_.push_back(s);
    // Next contact: the lowest point comes back down to the ground (root of a smooth function).
    auto height = [&](double dt) {
      const Eigen::Vector3d cc = s.c0 + s.v0 * dt + 0.5 * kG * dt * dt;
      return cc.z() + LowestPointOffset(obj, Rotate(s.spin, dt, s.r0)).z() - p.ground_z_m;
    };
    double lo = 2e-3, hi = lo;
    const double max_dt = 2.0 * out / kGravity_m_s2 + 0.5;
    while (hi < max_dt && height(hi) > 0) {
      lo = hi;
      hi += 5e-4;
    }
    if (height(hi) > 0) break;  // no further contact found (should not happen)
    for (int it = 0; it < 60; ++it) {
      const double mid = 0.5 * (lo + hi);
      (height(mid) > 0 ? lo : hi) = mid;
    }
    const double dt = 0.5 * (lo + hi);
    c = s.c0 + s.v0 * dt + 0.5 * kG * dt * dt;
    v_in = s.v0 + kG * dt;
    r = Rotate(s.spin, dt, s.r0);
    spin = s.spin;
    tc += dt;
  }
  return t;
}

const Trajectory::Segment& Trajectory::SegmentAt(double t) const {
  // segments_[0] is the flight before the first contact; segments_[k>0] start at contact k-1.
  const Segment* seg = &segments_[0];
  for (size_t k = 1; k < segments_.size(); ++k) {
    if (t >= segments_[k].t0) seg = &segments_[k];
  }
  return *seg;
}

Pose Trajectory::At(double t) const {
  const Segment& s = SegmentAt(t);
  const double dt = t - s.t0;
  if (s.resting) return Pose{s.c0, s.r0};
  if (s.contact) {
    const double dip = s.squash_m * std::sin(std::numbers::pi * dt / s.contact_s);
    Pose p{s.c0 + s.v0 * dt - Eigen::Vector3d(0, 0, dip), Rotate(s.spin, dt, s.r0)};
    // The shape squashed about the ground: the centre's dip over its height above it.
    p.squash = (s.height_m - dip) / s.height_m;
    p.ground_z_m = ground_z_m_;
    // The rigid pose is the one whose squash puts the centre where it is.
    p.center.z() = ground_z_m_ + s.height_m;
    return p;
  }
  return Pose{s.c0 + s.v0 * dt + 0.5 * kG * dt * dt, Rotate(s.spin, dt, s.r0)};
}

Eigen::Vector3d Trajectory::Velocity(double t) const {
  const Segment& s = SegmentAt(t);
  if (s.resting) return Eigen::Vector3d::Zero();
  if (s.contact) {
    const double rate = s.squash_m * std::numbers::pi / s.contact_s *
                        std::cos(std::numbers::pi * (t - s.t0) / s.contact_s);
    return s.v0 - Eigen::Vector3d(0, 0, rate);
  }
  return s.v0 + kG * (t - s.t0);
}

}  // namespace avd::synth
