// Ballistic flight, bounces and the speed of sound (paper §III: d = c·v·T/(c − v) ≈ v·T).
// World frame = the lidar's: x forward, y left, z up; the ground is the plane z = ground_z.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

#include "libavd/core/air.h"
#include "libavd/synth/catalogue.h"

namespace avd::synth {

constexpr double kGravity_m_s2 = 9.81;
using avd::kSpeedOfLight_m_s;  // libavd/core/air.h
using avd::SpeedOfSound;

struct Pose {
  Eigen::Vector3d center;
  Eigen::Matrix3d rotation;  // object frame → world
  // A soft contact squashes the object along the vertical about the ground plane: a world point
  // p of the rigid pose is drawn at (p.x, p.y, ground_z + squash·(p.z − ground_z)). 1: rigid.
  double squash = 1.0;
  double ground_z_m = 0.0;
};

// Vector from the object's centre to its lowest point for an orientation, and so the height of
// the centre above the ground when it rests on it.
Eigen::Vector3d LowestPointOffset(const ObjectSpec& object, const Eigen::Matrix3d& rotation);

struct Contact {
  double t_s = 0;           // on the video clock
  Eigen::Vector3d point_m;  // where it touches the ground
  Eigen::Vector3d center_m;
  double impact_speed_m_s = 0;  // normal speed into the ground
  double out_speed_m_s = 0;     // normal speed out (0: comes to rest)
};

struct TrajectoryParams {
  const ObjectSpec* object = nullptr;
  double restitution = 0.5;
  double ground_z_m = 0;
  Eigen::Vector3d first_contact_point;  // on the ground
  double t_first_contact_s = 1.0;
  Eigen::Vector3d velocity_in;  // just before the first contact
  Eigen::Matrix3d rotation_at_contact = Eigen::Matrix3d::Identity();
  Eigen::Vector3d spin_in;        // rad/s, world frame
  double tangential_keep = 0.75;  // horizontal speed kept through a bounce
  double rest_speed_m_s = 1.0;    // below this out-speed the object stays down (a hop under 5 cm)
  double t_end_s = 2.0;           // no contacts are planned past this
  // Soft contacts (0: rigid, the bounce is instantaneous). The object stays on the ground this
  // long at each contact: its lowest point stops while its centre goes on down and comes back
  // (a half-sine squash, as under the half-sine contact force of the sound), and it leaves at
  // the end, so every later contact comes this much later.
  double contact_s = 0;
};

// A piecewise ballistic trajectory through its contacts with the ground.
class Trajectory {
 public:
  static Trajectory Plan(const TrajectoryParams& params);

  Pose At(double t_s) const;
  Eigen::Vector3d Velocity(double t_s) const;
  // The object enters at the top of its flight (let go by a hand nobody sees) and is not in the
  // scene before.
  double release_s() const { return release_s_; }
  bool Present(double t_s) const { return t_s >= release_s_; }
  const std::vector<Contact>& contacts() const { return contacts_; }

 private:
  struct Segment {
    double t0 = 0;
    Eigen::Vector3d c0, v0, spin;
    Eigen::Matrix3d r0;
    bool resting = false;
    // A soft contact: the centre dips by squash_m·sin(π·dt/contact_s) under c0 (v0 horizontal)
    // while the shape squashes about the ground so its lowest point stays on it.
    bool contact = false;
    double contact_s = 0, squash_m = 0, height_m = 0;
  };
  const Segment& SegmentAt(double t) const;
  static Segment ContactSegment(const TrajectoryParams& p, double tc, const Eigen::Vector3d& c,
                                const Eigen::Vector3d& v_in, const Eigen::Matrix3d& r,
                                const Eigen::Vector3d& spin, double mean_speed);

  std::vector<Segment> segments_;  // segments_[k] holds from segments_[k].t0 to the next t0
  double ground_z_m_ = 0;
  double release_s_ = 0;
  std::vector<Contact> contacts_;
};

}  // namespace avd::synth
