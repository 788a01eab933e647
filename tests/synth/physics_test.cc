// The synth's physics (synth/physics.cc): trajectories, bounces, the rendered solid's lowest point.
#include "libavd/synth/physics.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <limits>
#include <numbers>

#include "libavd/synth/render.h"
#include "libavd/synth/rng.h"

namespace avd::synth {
namespace {

TEST(Physics, TrajectoryLandsOnTheAnchorAndBouncesWithItsRestitution) {
  for (const ObjectSpec& obj : Objects()) {
    TrajectoryParams p;
    p.object = &obj;
    p.restitution = 0.6;
    p.ground_z_m = -1.35;
    p.first_contact_point = Eigen::Vector3d(20, 3, -1.35);
    p.t_first_contact_s = 0.8123;
    p.velocity_in = Eigen::Vector3d(0.5, -0.3, -3.5);
    p.rotation_at_contact =
        Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
    p.spin_in = Eigen::Vector3d(3, -5, 2);
    p.t_end_s = 2.0;
    const Trajectory t = Trajectory::Plan(p);
    ASSERT_GE(t.contacts().size(), 2u) << obj.id;
    const Contact& c0 = t.contacts()[0];
    EXPECT_NEAR(c0.t_s, 0.8123, 1e-12);
    EXPECT_LT((c0.point_m - p.first_contact_point).norm(), 1e-9) << obj.id;
    EXPECT_NEAR(c0.impact_speed_m_s, 3.5, 1e-9);
    EXPECT_NEAR(c0.out_speed_m_s, 2.1, 1e-9);
    // Continuous through the contact, and never below the ground.
    EXPECT_LT((t.At(c0.t_s - 1e-7).center - t.At(c0.t_s + 1e-7).center).norm(), 1e-5);
    EXPECT_NEAR(t.release_s(), 0.8123 - 3.5 / kGravity_m_s2, 1e-12);
    EXPECT_NEAR(t.Velocity(t.release_s()).z(), 0.0, 1e-9) << "let go at the top of the flight";
    for (double tt = t.release_s(); tt < 2.0; tt += 0.001) {
      const Pose pose = t.At(tt);
      EXPECT_GT(pose.center.z() + LowestPointOffset(obj, pose.rotation).z(), p.ground_z_m - 2e-3)
          << obj.id << " t=" << tt;
    }
    // The second contact touches the ground, at the impact speed the first one sent it off with.
    const Contact& c1 = t.contacts()[1];
    EXPECT_NEAR(c1.point_m.z(), p.ground_z_m, 1e-6) << obj.id;
    // Ballistic in between: what it gains or loses in speed is the height its centre fell (the
    // lowest point shifts as it spins, most for the long lopsided objects).
    EXPECT_NEAR(c1.impact_speed_m_s * c1.impact_speed_m_s,
                2.1 * 2.1 + 2 * kGravity_m_s2 * (c0.center_m.z() - c1.center_m.z()), 1e-6)
        << obj.id;
    // Independently of how Plan solved it: scanning the planned flight (0.1 ms steps), the
    // lowest point meets the ground again at c1's time and not before, and the centre then falls
    // at c1's impact speed.
    auto gap_m = [&](double tt) {
      const Pose pose = t.At(tt);
      return pose.center.z() + LowestPointOffset(obj, pose.rotation).z() - p.ground_z_m;
    };
    double first_touch_s = -1;
    for (double tt = c0.t_s + 1e-3; tt < c1.t_s - 1e-4 && first_touch_s < 0; tt += 1e-4) {
      if (gap_m(tt) <= 0) first_touch_s = tt;
    }
    EXPECT_LT(first_touch_s, 0) << obj.id << ": touches the ground at " << first_touch_s
                                << " s, before the planned " << c1.t_s;
    EXPECT_NEAR(gap_m(c1.t_s), 0.0, 1e-9) << obj.id;
    const double h = 1e-6;
    EXPECT_NEAR((t.At(c1.t_s - 2 * h).center.z() - t.At(c1.t_s - h).center.z()) / h,
                c1.impact_speed_m_s, 1e-4)
        << obj.id;
    // Its centre's height at rest on the ground lies in (0, BoundingRadius]: so much can it differ.
    EXPECT_NEAR(c1.impact_speed_m_s, 2.1, 2 * kGravity_m_s2 * BoundingRadius(obj) / 2.1) << obj.id;
  }
}

TEST(Physics, LowestPointIsWhereTheRenderedSolidEndsForEveryPart) {
  // The ground contact (physics) and the silhouette (renderer) must agree on the object's
  // geometry, compounds included: rays cast upwards from under the object in a 1 mm grid first
  // hit it no lower than LowestPointOffset, and some hit within a few millimetres of it.
  Rng rng(5);
  for (const ObjectSpec& obj : Objects()) {
    for (int trial = 0; trial < 3; ++trial) {
      const Eigen::Matrix3d r =
          Eigen::AngleAxisd(
              rng.Uniform(0, 6.28),
              Eigen::Vector3d(rng.Normal(0, 1), rng.Normal(0, 1), rng.Normal(0, 1)).normalized())
              .toRotationMatrix();
      const Eigen::Vector3d low = LowestPointOffset(obj, r);
      const double br = BoundingRadius(obj);
      double lowest_hit = std::numeric_limits<double>::infinity();
      for (double x = low.x() - 0.02; x <= low.x() + 0.02; x += 0.001) {
        for (double y = low.y() - 0.02; y <= low.y() + 0.02; y += 0.001) {
          const Eigen::Vector3d o_w(x, y, -2 * br), d_w(0, 0, 1);
          double s;
          Eigen::Vector3d p, n;
          if (IntersectObject(obj, r.transpose() * o_w, r.transpose() * d_w, &s, &p, &n)) {
            lowest_hit = std::min(lowest_hit, o_w.z() + s);
          }
        }
      }
      EXPECT_GE(lowest_hit, low.z() - 1e-9) << obj.id;
      EXPECT_LT(lowest_hit, low.z() + 3e-3) << obj.id;
      EXPECT_LE(low.norm(), br + 1e-9) << obj.id;
    }
  }
}

// Soft contacts (TrajectoryParams::contact_s): on the ground for the contact's duration, the
// lowest point of the squashed shape stays on the ground while the centre dips and comes back,
// and the object leaves contact_s later, so the next contact comes exactly that much later (a
// sphere: its orientation does not change where it lands).
TEST(Physics, SoftContactSquashesOnTheGroundAndLeavesLater) {
  const ObjectSpec* ball = nullptr;
  for (const ObjectSpec& o : Objects()) {
    if (o.id == "foam_ball") ball = &o;
  }
  ASSERT_NE(ball, nullptr);
  TrajectoryParams p;
  p.object = ball;
  p.restitution = 0.6;
  p.ground_z_m = -1.35;
  p.first_contact_point = Eigen::Vector3d(10, 1, -1.35);
  p.t_first_contact_s = 0.5;
  p.velocity_in = Eigen::Vector3d(0.4, 0, -4.0);
  p.spin_in = Eigen::Vector3d(0, 2, 0);
  const Trajectory rigid = Trajectory::Plan(p);
  p.contact_s = 3e-3;
  const Trajectory soft = Trajectory::Plan(p);
  ASSERT_GE(rigid.contacts().size(), 2u);
  ASSERT_EQ(soft.contacts().size(), rigid.contacts().size());
  EXPECT_DOUBLE_EQ(soft.contacts()[0].t_s, rigid.contacts()[0].t_s);
  for (size_t k = 1; k < soft.contacts().size(); ++k) {
    EXPECT_NEAR(soft.contacts()[k].t_s - rigid.contacts()[k].t_s, 3e-3 * static_cast<double>(k),
                1e-9)
        << k;
  }
  const double h0 = ball->parts[0].size_m.x();  // the radius: the centre's height at contact
  double deepest = 0;
  for (double f : {0.1, 0.3, 0.5, 0.7, 0.9}) {
    const double t = 0.5 + f * 3e-3;
    const Pose pose = soft.At(t);
    ASSERT_LT(pose.squash, 1.0) << f;
    // The drawn lowest point: the rigid one (on the ground) through the squash: on the ground.
    const double lowest = pose.center.z() + LowestPointOffset(*ball, pose.rotation).z();
    EXPECT_NEAR(p.ground_z_m + pose.squash * (lowest - p.ground_z_m), p.ground_z_m, 1e-12) << f;
    const double centre = p.ground_z_m + pose.squash * (pose.center.z() - p.ground_z_m);
    const double dip = p.ground_z_m + h0 - centre;
    EXPECT_GT(dip, 0) << f;
    deepest = std::max(deepest, dip);
  }
  // The deepest dip: the mean of the speeds in and out over the spring's rate, v·τ/π.
  EXPECT_NEAR(deepest, 0.5 * (4.0 + 2.4) * 3e-3 / std::numbers::pi, 1e-9);
  // After it: rigid again, in flight.
  EXPECT_EQ(soft.At(0.5 + 3.1e-3).squash, 1.0);
  EXPECT_GT(soft.At(0.5 + 3.1e-3).center.z(), p.ground_z_m + h0);
}

}  // namespace
}  // namespace avd::synth
