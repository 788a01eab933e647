#include "libavd/synth/camera.h"

#include <cmath>

namespace avd::synth {

bool Camera::Project(const Eigen::Vector3d& p_w, Eigen::Vector2d* uv) const {
  const Eigen::Vector3d p = ToCamera(p_w);
  if (p.z() <= 1e-9) return false;
  *uv = Eigen::Vector2d(fx * p.x() / p.z() + cx, fy * p.y() / p.z() + cy);
  return true;
}

Eigen::Vector3d Camera::Ray(double u, double v) const {
  return r_cw.transpose() * Eigen::Vector3d((u - cx) / fx, (v - cy) / fy, 1.0);
}

Eigen::Matrix3d LevelRotation(const Eigen::Vector3d& forward_w) {
  const Eigen::Vector3d f = forward_w.normalized();
  const Eigen::Vector3d up(0, 0, 1);
  const Eigen::Vector3d right = f.cross(up).normalized();
  const Eigen::Vector3d down = f.cross(right);
  Eigen::Matrix3d r;
  r.row(0) = right.transpose();
  r.row(1) = down.transpose();
  r.row(2) = f.transpose();
  return r;
}

void AimAt(Camera* cam, const Eigen::Vector3d& target_w, double u, double v) {
  const Eigen::Vector3d d = target_w - cam->center_w;
  double yaw = std::atan2(d.y(), d.x());
  double pitch = std::atan2(d.z(), std::hypot(d.x(), d.y()));
  // A few fixed-point steps: move the axis by the angle the target still misses by.
  for (int it = 0; it < 8; ++it) {
    const Eigen::Vector3d f(std::cos(pitch) * std::cos(yaw), std::cos(pitch) * std::sin(yaw),
                            std::sin(pitch));
    cam->r_cw = LevelRotation(f);
    Eigen::Vector2d uv;
    if (!cam->Project(target_w, &uv)) break;
    // Seen too far right: turn right (the world's y points left, so the yaw falls); seen too
    // low: tilt down (the pitch falls).
    yaw -= std::atan((uv.x() - u) / cam->fx);
    pitch -= std::atan((uv.y() - v) / cam->fy);
  }
  const Eigen::Vector3d f(std::cos(pitch) * std::cos(yaw), std::cos(pitch) * std::sin(yaw),
                          std::sin(pitch));
  cam->r_cw = LevelRotation(f);
}

}  // namespace avd::synth
