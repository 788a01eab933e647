// Rendering a clip's frames: a static textured background (ground, markers, tree line, sky)
// computed once, the object ray-cast analytically at several instants within the exposure
// (motion blur) and per row when the shutter rolls, distractors, and sensor noise.
#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "libavd/synth/scene.h"

namespace avd::synth {

struct RenderedFrame {
  cv::Mat bgr;       // CV_8UC3
  cv::Mat coverage;  // CV_32F object coverage in [0, 1] over `roi` (empty when not visible)
  cv::Rect roi;      // where coverage lies in the frame
};

class FrameRenderer {
 public:
  FrameRenderer(const ClipPlan& clip, const std::vector<Anchor>& anchors, const Rig& rig,
                bool sensor_noise = true);

  const cv::Mat& background() const { return background_; }
  // Frame `index` of the clip (exposure centred on its PTS).
  RenderedFrame Render(size_t index) const;
  // The object alone at instant t (no blur): coverage over roi; for tests.
  RenderedFrame RenderObjectAt(double t_s) const;

 private:
  void RenderObject(double t_mid_s, RenderedFrame* out, int samples, double exposure_s,
                    double readout_s) const;
  void DrawDistractor(double t_s, cv::Mat* img) const;
  int BlurSamples(const Take& take, double t_mid_s) const;
  // The throw in the scene around t_s (a long recording's take, or the clip's own); null: none.
  const Take* TakeAt(double t_s) const;

  const ClipPlan& clip_;
  Take own_;  // the clip's own throw, when it has no takes
  bool noise_;
  cv::Mat background_;
  // Sensor noise, larger than a frame: each frame reads it at its own offset. Kept as its
  // positive and negative parts so that adding it is two saturating SIMD passes.
  cv::Mat noise_plus_;
  cv::Mat noise_minus_;
};

// Ray test against one solid in its own frame (centred at its origin); true with the hit distance
// along the (unit) ray, the local point and normal.
bool IntersectPart(const Part& part, const Eigen::Vector3d& o, const Eigen::Vector3d& d, double* s,
                   Eigen::Vector3d* p, Eigen::Vector3d* n);
// The nearest hit over an object's parts (ray in the object's frame): the point is in the frame
// of the part hit, `part` its index.
bool IntersectObject(const ObjectSpec& obj, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                     double* s, Eigen::Vector3d* p, Eigen::Vector3d* n, int* part = nullptr);

// Rays against the static world (ground, marker boards, far tree line): hit distance along a
// normalised direction, or +inf. `what` says what was hit (0 none, 1 ground, 2 marker, 3 far).
double CastStatic(const std::vector<Anchor>& anchors, double ground_z, const Eigen::Vector3d& o,
                  const Eigen::Vector3d& d, int* what, double far_range_m = 150.0);

}  // namespace avd::synth
