// Helpers of the pipeline tests: the audio rate, noise from the suite's own generator, impacts.
#pragma once

#include <cstddef>
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "libavd/pipeline/sequence.h"
#include "libavd/synth/audio.h"
#include "libavd/synth/catalogue.h"
#include "libavd/synth/render.h"
#include "libavd/synth/rng.h"
#include "libavd/synth/session.h"

namespace avd::pipeline::test_helpers {

inline constexpr int kRate = 48000;
// The buried hits' peak over the noise RMS (at 1.5 some onsets land 1 ms early or 8 ms late).
inline constexpr double kWeakPeakRatio = 1.7;

// Gaussian noise from the suite's own generator: std::normal_distribution differs across
// standard libraries, and these tests compare numbers.
inline std::vector<float> Noise(size_t n, double rms, uint32_t seed) {
  synth::Rng g(seed);
  std::vector<float> x(n);
  for (float& v : x) v = static_cast<float>(g.Normal(0.0, rms));
  return x;
}

inline synth::ImpactParams Impact(const char* material, double t_arrival_s, double range_m) {
  synth::ImpactParams p;
  p.material = &synth::MaterialByName(material);
  p.t_arrival_s = t_arrival_s;
  p.range_m = range_m;
  p.impact_speed_m_s = 3.0;
  return p;
}

// A synthetic clip rendered in memory (no codec): the truth is exact.
struct RenderedClip {
  synth::ClipPlan plan;
  Sequence seq;
  std::vector<cv::Mat> coverage;  // per frame, the object's coverage over `roi`
  std::vector<cv::Rect> roi;
};

inline RenderedClip Render(uint64_t seed, const char* material) {
  synth::SynthOptions o;
  o.out_dir = "unused";  // planned and rendered in memory only
  o.clips = 1;
  o.seed = seed;
  o.width = 480;
  o.height = 270;
  o.duration_s = 1.2;
  o.range_min_m = 4;
  o.range_max_m = 12;
  o.materials = {material};
  o.visual_distractor_prob = 0;
  o.sound_distractor_prob = 0;
  o.throw_prob = 0;
  o.progress = false;
  synth::SessionPlan plan = synth::PlanSession(o);
  RenderedClip r{plan.clips.at(0), {}, {}, {}};
  const synth::FrameRenderer renderer(r.plan, plan.anchors, plan.rig, /*sensor_noise=*/true);
  for (size_t i = 0; i < r.plan.frame_ticks.size(); ++i) {
    synth::RenderedFrame f = renderer.Render(i);
    r.seq.frames.push_back(f.bgr);
    r.seq.pts_s.push_back(r.plan.FramePts(i));
    r.coverage.push_back(f.coverage);
    r.roi.push_back(f.roi);
  }
  r.seq.audio = synth::RenderClipAudio(&r.plan, {});
  r.seq.audio_rate = kRate;
  r.seq.temperature_c = r.plan.temperature_c;
  r.seq.material = material;
  r.seq.id = r.plan.id;
  return r;
}

}  // namespace avd::pipeline::test_helpers
