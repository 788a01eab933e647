// The synth's renderer (synth/render.cc): the object's centroid follows its trajectory.
#include "libavd/synth/render.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "libavd/synth/physics.h"
#include "libavd/synth/session.h"
#include "synth/synth_support.h"

namespace avd::synth {
namespace {

using test_helpers::Small;

TEST(Render, CentroidFollowsTheAnalyticTrajectory) {
  SynthOptions o = Small("unused", 6, 11);
  o.noise_sigma = 0;
  o.exposure_s = 1.0 / 480;
  const SessionPlan plan = PlanSession(o);
  int checked = 0;
  double worst = 0;
  for (const ClipPlan& c : plan.clips) {
    // A lopsided compound's silhouette centroid is not its centre of mass's image.
    if (c.object->parts.size() > 1) continue;
    const FrameRenderer r(c, plan.anchors, plan.rig, /*sensor_noise=*/false);
    for (size_t i = 0; i < c.frame_ticks.size(); i += 7) {
      const double t = c.FramePts(i);
      bool near_contact = false;
      for (const Contact& k : c.trajectory.contacts())
        near_contact |= std::abs(k.t_s - t) < 0.6 * c.exposure_s;
      near_contact |= std::abs(c.trajectory.release_s() - t) < 0.6 * c.exposure_s;
      if (near_contact) continue;
      const RenderedFrame f = r.Render(i);
      if (f.coverage.empty()) continue;
      const cv::Moments m = cv::moments(f.coverage);
      if (m.m00 < 30) continue;  // mostly out of view
      const cv::Rect& roi = f.roi;
      if (roi.x == 0 || roi.y == 0 || roi.x + roi.width == o.width ||
          roi.y + roi.height == o.height)
        continue;
      // The blurred image's centroid is the mean position over the exposure.
      Eigen::Vector2d mean(0, 0);
      for (int k = 0; k < 16; ++k) {
        Eigen::Vector2d uv;
        c.camera.Project(c.trajectory.At(t + c.exposure_s * ((k + 0.5) / 16 - 0.5)).center, &uv);
        mean += uv / 16;
      }
      const Eigen::Vector2d got(roi.x + m.m10 / m.m00, roi.y + m.m01 / m.m00);
      EXPECT_LT((got - mean).norm(), 0.5) << c.id << " (" << c.object->id << ") frame " << i;
      worst = std::max(worst, (got - mean).norm());
      ++checked;
    }
  }
  EXPECT_GT(checked, 50);
  RecordProperty("frames_checked", checked);
  RecordProperty("worst_centroid_error_px", std::to_string(worst));
}

}  // namespace
}  // namespace avd::synth
