// Pinhole cameras (the phone with its optional telescope, the ZED): OpenCV conventions, x right,
// y down, z forward; pixel (0, 0) is the centre of the top-left pixel.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace avd::synth {

struct Camera {
  int width = 1280;
  int height = 720;
  double fx = 1024, fy = 1024, cx = 639.5, cy = 359.5;
  Eigen::Matrix3d r_cw = Eigen::Matrix3d::Identity();  // world → camera rotation
  Eigen::Vector3d center_w = Eigen::Vector3d::Zero();  // camera centre in the world

  Eigen::Vector3d ToCamera(const Eigen::Vector3d& p_w) const { return r_cw * (p_w - center_w); }
  // Pixel of a world point; false when it lies behind the camera.
  bool Project(const Eigen::Vector3d& p_w, Eigen::Vector2d* uv) const;
  // World direction (not normalised) of the ray through pixel (u, v).
  Eigen::Vector3d Ray(double u, double v) const;
};

// World → camera rotation of a level camera (no roll: its x axis is horizontal) whose optical
// axis points along `forward_w` (world z up).
Eigen::Matrix3d LevelRotation(const Eigen::Vector3d& forward_w);

// Turns a level camera so that the world point `target_w` lands on pixel (u, v).
void AimAt(Camera* cam, const Eigen::Vector3d& target_w, double u, double v);

}  // namespace avd::synth
