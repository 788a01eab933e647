#include "libavd/synth/session.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <fstream>
#include <map>
#include <numbers>
#include <numeric>
#include <opencv2/imgproc.hpp>

#include "libavd/core/error.h"
#include "libavd/core/json.h"
#include "libavd/core/output.h"
#include "libavd/core/parallel.h"
#include "libavd/core/paths.h"
#include "libavd/core/progress.h"
#include "libavd/core/rle.h"
#include "libavd/core/stats.h"
#include "libavd/core/version.h"
#include "libavd/lidar/lvx.h"
#include "libavd/media/clip_writer.h"
#include "libavd/stereo/depth_map.h"
#include "libavd/synth/audio.h"
#include "libavd/synth/render.h"
#include "libavd/synth/rng.h"
#include "libavd/synth/sensors.h"

namespace fs = std::filesystem;

namespace avd::synth {
using nlohmann::json;
namespace {
constexpr const char* kComponent = "synth.session";

json Vec(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

json PartsJson(const ObjectSpec& o) {
  json parts = json::array();
  for (const Part& p : o.parts) {
    parts.push_back(
        {{"shape", ShapeName(p.shape)}, {"size_m", Vec(p.size_m)}, {"offset_m", Vec(p.offset_m)}});
  }
  return parts;
}
json Mat3(const Eigen::Matrix3d& m) {
  json rows = json::array();
  for (int r = 0; r < 3; ++r) rows.push_back(json::array({m(r, 0), m(r, 1), m(r, 2)}));
  return rows;
}
json Extrinsic(const Eigen::Matrix3d& r_cw, const Eigen::Vector3d& center_w) {
  // p_cam = R p_lidar + t with t = -R C.
  return {{"rotation", Mat3(r_cw)}, {"translation_m", Vec(-(r_cw * center_w))}};
}

Eigen::Matrix3d RandomRotation(Rng* rng) {
  // Uniform unit quaternion (Shoemake).
  const double u1 = rng->Uniform(), u2 = rng->Uniform(), u3 = rng->Uniform();
  const Eigen::Quaterniond q(
      std::sqrt(u1) * std::cos(2 * kPi * u3), std::sqrt(1 - u1) * std::sin(2 * kPi * u2),
      std::sqrt(1 - u1) * std::cos(2 * kPi * u2), std::sqrt(u1) * std::sin(2 * kPi * u3));
  return q.normalized().toRotationMatrix();
}

Eigen::Vector3d RandomUnit(Rng* rng) {
  const double z = rng->Uniform(-1, 1), a = rng->Uniform(0, 2 * kPi);
  const double r = std::sqrt(1 - z * z);
  return Eigen::Vector3d(r * std::cos(a), r * std::sin(a), z);
}

Rig MakeRig(const SynthOptions& o) {
  Rig rig;
  rig.zed.width = 1280;
  rig.zed.height = 720;
  rig.zed.fx = rig.zed.fy = 520;  // ZED 2 at HD720: a wide (~100°) lens
  rig.zed.cx = 639.5;
  rig.zed.cy = 359.5;
  rig.zed.center_w = rig.zed_m;
  const double pitch = -4.0 * kPi / 180.0;
  rig.zed.r_cw = LevelRotation(Eigen::Vector3d(std::cos(pitch), 0, std::sin(pitch)));
  (void)o;
  return rig;
}

// Base orientation of the phone on the rig: looking along the lidar's x axis, level.
Eigen::Matrix3d PhoneBaseRotation() { return LevelRotation(Eigen::Vector3d(1, 0, 0)); }

std::string ClipId(int i) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "clip_%03d", i);
  return buf;
}

// A long recording's take k: "t000".
std::string TakeId(int k) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "t%03d", k);
  return buf;
}
}  // namespace

namespace {
// Whether anchor a's board cuts a line of sight from the phone or the ZED to where objects land
// at anchor b (just above the ground, and half a metre up where they fall): people lay markers
// out so that none hides another, and a hidden anchor makes the ZED baseline measure the nearer
// board.
bool Hides(const Rig& rig, const Anchor& a, const Anchor& b) {
  for (const Eigen::Vector3d& eye : {rig.phone_m, rig.zed.center_w}) {
    for (const double up_m : {0.05, 0.5}) {
      const Eigen::Vector3d to = b.contact_point_m + Eigen::Vector3d(0, 0, up_m) - eye;
      int what = 0;
      const double s = CastStatic({a}, rig.ground_z(), eye, to.normalized(), &what, 1e9);
      if (what == 2 && s < to.norm()) return true;
    }
  }
  return false;
}

// A long recording's camera (SynthOptions::events_per_minute): the phone's own lens, level,
// looking straight ahead at the ground at the anchors' geometric-mean range, which lands on
// 0.6 of the frame's height (the horizon above the middle).
Camera FixedCamera(const SynthOptions& o, const Rig& rig) {
  Camera cam;
  cam.width = o.width;
  cam.height = o.height;
  cam.fx = cam.fy = o.focal_px > 0 ? o.focal_px : 0.8 * o.width;
  cam.cx = 0.5 * o.width - 0.5;
  cam.cy = 0.5 * o.height - 0.5;
  cam.center_w = rig.phone_m;
  const double range = std::sqrt(o.range_min_m * o.range_max_m);
  AimAt(&cam, Eigen::Vector3d(rig.phone_m.x() + range, rig.phone_m.y(), rig.ground_z()),
        0.5 * o.width, 0.6 * o.height);
  return cam;
}

// Whether the fixed camera sees an anchor: where objects land and 0.6 m over it, 4 % inside the
// frame.
bool InView(const Camera& cam, const Anchor& a) {
  for (const double up_m : {0.0, 0.6}) {
    Eigen::Vector2d uv;
    if (!cam.Project(a.contact_point_m + Eigen::Vector3d(0, 0, up_m), &uv)) return false;
    if (uv.x() < 0.04 * cam.width || uv.x() > 0.96 * cam.width || uv.y() < 0.04 * cam.height ||
        uv.y() > 0.96 * cam.height)
      return false;
  }
  return true;
}

// Anchors: ranges stratified (uniform in sqrt(range), which gives the close, mid and far bins of
// 2-65 m about 27/35/38 % of the anchors) so that even a small session covers every distance
// bin; azimuths within the lidar's and the ZED's view.
std::vector<Anchor> PlanAnchors(const SynthOptions& o, const Rig& rig, Rng* rng) {
  const bool fixed = o.events_per_minute > 0;  // one camera sees them all
  const int n_anchors = o.anchors > 0 ? o.anchors
                        : fixed       ? 4
                                      : (o.clips + o.clips_per_anchor - 1) / o.clips_per_anchor;
  const Camera cam = FixedCamera(o, rig);
  const double max_az = std::atan(0.45 * o.width / cam.fx);
  std::vector<int> order(static_cast<size_t>(n_anchors));
  std::iota(order.begin(), order.end(), 0);
  for (int i = n_anchors - 1; i > 0; --i)
    std::swap(order[static_cast<size_t>(i)], order[static_cast<size_t>(rng->Int(0, i))]);
  const double cam_height = rig.phone_m.z() - rig.ground_z();
  std::vector<Anchor> anchors;
  for (int j = 0; j < n_anchors; ++j) {
    Anchor a;
    char id[16];
    std::snprintf(id, sizeof(id), "A%02d", j);
    a.id = id;
    double frac = (order[static_cast<size_t>(j)] + rng->Uniform(0.1, 0.9)) / n_anchors;
    // An azimuth in the lidar's and the ZED's view where it hides no anchor and none hides it
    // (the last of 64 draws if none is clear); for the fixed camera of a long recording, in its
    // view too (the range drawn again within its stratum).
    for (int attempt = 0; attempt < 64; ++attempt) {
      if (fixed && attempt > 0)
        frac = (order[static_cast<size_t>(j)] + rng->Uniform(0.1, 0.9)) / n_anchors;
      const double sq =
          std::sqrt(o.range_min_m) + frac * (std::sqrt(o.range_max_m) - std::sqrt(o.range_min_m));
      const double range = sq * sq;
      const double horiz = std::sqrt(std::max(range * range - cam_height * cam_height, 0.25));
      const double az =
          fixed ? rng->Uniform(-max_az, max_az) : rng->Uniform(-30.0, 30.0) * kPi / 180.0;
      const Eigen::Vector3d away(std::cos(az), std::sin(az), 0);
      a.contact_point_m =
          Eigen::Vector3d(rig.phone_m.x(), rig.phone_m.y(), rig.ground_z()) + horiz * away;
      a.marker.normal = -away;
      a.marker.center_m =
          a.contact_point_m + 0.35 * away + Eigen::Vector3d(0, 0, 0.5 * a.marker.height_m);
      if ((!fixed || InView(cam, a)) &&
          std::none_of(anchors.begin(), anchors.end(),
                       [&](const Anchor& p) { return Hides(rig, p, a) || Hides(rig, a, p); }))
        break;
    }
    a.hint_m = a.marker.center_m +
               Eigen::Vector3d(rng->Normal(0, 0.25), rng->Normal(0, 0.25), rng->Normal(0, 0.1));
    anchors.push_back(a);
  }
  return anchors;
}

// `n` items cycling through `pool`, in a shuffled order: materials and anchors balanced over
// the clips.
template <class T>
std::vector<T> Balanced(int n, const std::vector<T>& pool, Rng* rng) {
  std::vector<T> out;
  out.reserve(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) out.push_back(pool[static_cast<size_t>(i) % pool.size()]);
  for (int i = n - 1; i > 0; --i)
    std::swap(out[static_cast<size_t>(i)], out[static_cast<size_t>(rng->Int(0, i))]);
  return out;
}

// Camera: zoom so that the object stays tens of pixels wide, aimed at the anchor.
void PlanCamera(const SynthOptions& o, const Rig& rig, const Anchor& anchor, double f_base, Rng* r,
                ClipPlan* c) {
  const double range = (anchor.contact_point_m - rig.phone_m).norm();
  const double size = CharacteristicSize(*c->object);
  c->zoom = std::clamp(std::round(2.0 * o.target_object_px * range / (size * f_base)) / 2.0, 1.0,
                       o.max_zoom);
  c->camera.width = o.width;
  c->camera.height = o.height;
  c->camera.fx = c->camera.fy = f_base * c->zoom;
  c->camera.cx = 0.5 * o.width - 0.5 + r->Uniform(-3, 3);
  c->camera.cy = 0.5 * o.height - 0.5 + r->Uniform(-3, 3);
  c->camera.center_w = rig.phone_m;
  AimAt(&c->camera, anchor.contact_point_m, o.width * (0.5 + r->Uniform(-0.08, 0.08)),
        o.height * r->Uniform(0.58, 0.68));
}

// The frame whose PTS is the last at or before t_s (-1: none): frames are sorted by PTS.
int FrameAtOrBefore(const ClipPlan& c, double t_s) {
  const auto it = std::upper_bound(
      c.frame_ticks.begin(), c.frame_ticks.end(), t_s,
      [&](double t, int64_t tick) { return t < static_cast<double>(tick) / c.time_base_den; });
  return static_cast<int>(it - c.frame_ticks.begin()) - 1;
}

// The throw: a drop or a toss of `object` landing on the anchor at t_contact_s (moved off the
// frame grid), no contacts planned after t_end_s.
Trajectory PlanTrajectory(const SynthOptions& o, const Rig& rig, const Anchor& anchor,
                          const ClipPlan& c, const ObjectSpec* object, const MaterialSpec* material,
                          double t_contact, double t_end_s, Rng* r) {
  // The one frame within 0.1 ms of the contact (frames lie 1 ms apart at most), or its successor.
  for (const int f : {FrameAtOrBefore(c, t_contact), FrameAtOrBefore(c, t_contact) + 1}) {
    if (f >= 0 && f < static_cast<int>(c.frame_ticks.size()) &&
        std::abs(c.FramePts(static_cast<size_t>(f)) - t_contact) < 1e-4) {
      t_contact = c.FramePts(static_cast<size_t>(f)) + 3e-4;
      break;
    }
  }
  const bool toss = r->Bernoulli(o.throw_prob);
  const double vh = toss ? r->Uniform(0.6, 2.0) : r->Uniform(0.0, 0.25);
  const double dir = r->Uniform(0, 2 * kPi);
  TrajectoryParams tp;
  tp.object = object;
  tp.restitution = material->restitution * r->Uniform(0.9, 1.1);
  tp.ground_z_m = rig.ground_z();
  tp.first_contact_point = anchor.contact_point_m;
  tp.t_first_contact_s = t_contact;
  tp.velocity_in = Eigen::Vector3d(vh * std::cos(dir), vh * std::sin(dir), -r->Uniform(2.2, 4.5));
  tp.rotation_at_contact = RandomRotation(r);
  tp.spin_in = RandomUnit(r) * r->Uniform(2.0, 14.0);
  tp.t_end_s = t_end_s;
  tp.contact_s = o.soft_contacts ? material->contact_s : 0.0;
  return Trajectory::Plan(tp);
}

// The clip's own throw, its first contact within contact_frac of the clip.
void PlanThrow(const SynthOptions& o, const Rig& rig, const Anchor& anchor, Rng* r, ClipPlan* c) {
  const double t_contact = r->Uniform(o.contact_min_frac, o.contact_max_frac) * o.duration_s;
  c->trajectory =
      PlanTrajectory(o, rig, anchor, *c, c->object, c->material, t_contact, o.duration_s, r);
}

// The truth of each contact of `trajectory` the clip shows and hears before `t_end_s` (paper
// §III: seen after range/c, heard after range/v, so T = range·(1/v − 1/c)); contacts outside
// the frames or heard too late to judge are left out. `take`: EventTruth::take.
void PlanEvents(const SynthOptions& o, const Rig& rig, const Trajectory& trajectory, double t_end_s,
                int take, ClipPlan* c) {
  const auto n_frames = static_cast<int>(c->frame_ticks.size());
  for (const Contact& k : trajectory.contacts()) {
    if (k.t_s >= t_end_s) continue;
    EventTruth e;
    e.index = static_cast<int>(c->events.size());
    e.take = take;
    e.t_contact_s = k.t_s;
    e.point_m = k.point_m;
    e.range_m = (k.point_m - rig.phone_m).norm();
    e.depth_m = c->camera.ToCamera(k.point_m).z();
    e.t_sound_undrifted_s =
        k.t_s + e.range_m / c->speed_of_sound_m_s - e.range_m / kSpeedOfLight_m_s + c->t_hw_s;
    // The audio clock runs audio_drift_ppm fast from the clip's start (SynthOptions).
    e.t_sound_s = e.t_sound_undrifted_s * (1.0 + o.audio_drift_ppm * 1e-6);
    e.impact_speed_m_s = k.impact_speed_m_s;
    e.comes_to_rest = k.out_speed_m_s == 0;
    e.frame_e = FrameAtOrBefore(*c, k.t_s);
    e.frame_s = e.frame_e + 1;
    if (e.frame_e < 0 || e.frame_s >= n_frames || e.t_sound_s > o.duration_s - 0.05) continue;
    c->events.push_back(e);
  }
}

// An off-screen impact sound within [from_s, to_s], 30 ms clear of every event, about as loud
// as `ref`'s impact (of `material` and `object`) between 0.3 and 1.5 times; none when no room.
void PlanSoundDistractor(const SynthOptions& o, double from_s, double to_s, const EventTruth& ref,
                         const MaterialSpec& material, const ObjectSpec& object, Rng* r,
                         ClipPlan* c) {
  SoundDistractor d;
  d.kind = r->Bernoulli(0.5) ? "clap" : "knock";
  d.material =
      o.materials[static_cast<size_t>(r->Int(0, static_cast<int>(o.materials.size()) - 1))];
  bool clear = false;
  for (int tries = 0; tries < 50 && !clear; ++tries) {
    d.t_s = r->Uniform(from_s, to_s);
    clear = true;
    for (const EventTruth& e : c->events) clear &= std::abs(d.t_s - e.t_sound_s) > 0.03;
  }
  ImpactParams ip;
  ip.material = &material;
  ip.size_m = CharacteristicSize(object);
  ip.impact_speed_m_s = ref.impact_speed_m_s;
  ip.range_m = ref.range_m;
  d.level = ImpactPeak(ip) * r->Uniform(0.3, 1.5);
  if (clear) c->sounds.push_back(d);  // no room 30 ms clear of every impact: no distractor
}

// A moving distractor in view, and an off-screen impact sound 30 ms clear of every event.
void PlanDistractors(const SynthOptions& o, Rng* r, ClipPlan* c) {
  if (r->Bernoulli(o.visual_distractor_prob)) {
    c->visual = r->Bernoulli(0.5) ? VisualDistractor::kWalker : VisualDistractor::kBranch;
  }
  c->visual_side = r->Bernoulli(0.5) ? 1.0 : -1.0;
  c->visual_phase = r->Uniform();
  c->visual_scale = r->Uniform(0.25, 0.5);
  if (!r->Bernoulli(o.sound_distractor_prob) || c->events.empty()) return;
  PlanSoundDistractor(o, 0.05, o.duration_s - 0.1, c->events.front(), *c->material, *c->object, r,
                      c);
}

// The frames' clock and exposure.
void PlanFrames(const SynthOptions& o, ClipPlan* c) {
  const auto n_frames = static_cast<size_t>(std::floor(o.duration_s * o.fps + 1e-9));
  c->duration_s = o.duration_s;
  c->time_base_den = o.time_base_den;
  c->frame_ticks.reserve(n_frames);
  for (size_t k = 0; k < n_frames; ++k) {
    c->frame_ticks.push_back(
        static_cast<int64_t>(std::floor(static_cast<double>(k) * o.time_base_den / o.fps + 0.5)));
  }
  c->exposure_s = o.exposure_s;
  c->readout_s = o.readout_s;
  c->noise_sigma = o.noise_sigma;
}

// The soundtrack's noise and reverberation, and the seeds of the textures and noises.
void PlanNoise(const SynthOptions& o, Rng* r, ClipPlan* c) {
  const double ref_peak_2m = 0.6 / 2.0;  // a 3 m/s hit of a 10 cm wooden object, 2 m away
  c->noise_rms = o.audio_noise ? ref_peak_2m / std::pow(10.0, o.snr_2m_db / 20.0) *
                                     std::pow(10.0, r->Uniform(-2, 2) / 20.0)
                               : 0.0;
  c->wind_share = o.wind_share;
  c->reverb = r->Bernoulli(o.reverb_prob);
  c->reverb_rt60_s = o.reverb_rt60_s;
  c->texture_seed = r->Next();
  c->noise_seed = r->Next();
  c->audio_seed = r->Next();
}

// One clip of the session: its object, clocks, camera, throw, events, distractors and noise,
// drawn from its own stream `r` (so a clip's plan does not depend on the clips before it).
ClipPlan PlanClip(int i, const std::string& material, int anchor_index, const SynthOptions& o,
                  const SessionPlan& plan, Rng r) {
  const Rig& rig = plan.rig;
  const double f_base = o.focal_px > 0 ? o.focal_px : 0.8 * o.width;
  ClipPlan c;
  c.index = i;
  c.id = ClipId(i);
  c.material = &MaterialByName(material);
  const auto objects = ObjectsOf(c.material->name);
  c.object = objects[static_cast<size_t>(r.Int(0, static_cast<int>(objects.size()) - 1))];
  c.anchor = anchor_index;
  const Anchor& anchor = plan.anchors[static_cast<size_t>(c.anchor)];
  c.temperature_c = r.Uniform(o.temperature_min_c, o.temperature_max_c);
  c.speed_of_sound_m_s = SpeedOfSound(c.temperature_c);
  c.t_hw_s = plan.t_hw_session_s + r.Uniform(-o.t_hw_jitter_s, o.t_hw_jitter_s);
  PlanFrames(o, &c);
  PlanCamera(o, rig, anchor, f_base, &r, &c);
  PlanThrow(o, rig, anchor, &r, &c);
  PlanEvents(o, rig, c.trajectory, std::numeric_limits<double>::infinity(), -1, &c);
  PlanDistractors(o, &r, &c);
  PlanNoise(o, &r, &c);
  return c;
}

// Take k's frames (Take::frame_from/to) within its slot [slot_from_s, slot_to_s): from 0.1 s
// before the release to 0.3 s after its last sound (as a short clip holds its throw).
void PlanTakeWindow(int k, double slot_from_s, double slot_to_s, ClipPlan* c) {
  Take& t = c->takes[static_cast<size_t>(k)];
  double last_s = t.trajectory.release_s();
  for (const EventTruth& e : c->events)
    if (e.take == k) last_s = std::max(last_s, e.t_sound_s);
  const double from_s = std::max(slot_from_s, t.trajectory.release_s() - 0.1);
  const double to_s = std::min(slot_to_s - 1e-6, last_s + 0.3);  // the slot's end is the next one's
  const auto n = static_cast<int>(c->frame_ticks.size());
  t.frame_from = std::min(n - 1, FrameAtOrBefore(*c, from_s) + 1);
  t.frame_to = std::max(t.frame_from, std::min(n - 1, FrameAtOrBefore(*c, to_s)));
  // A frame exactly at from_s belongs to the window too.
  if (t.frame_from > 0 && c->FramePts(static_cast<size_t>(t.frame_from - 1)) >= from_s)
    --t.frame_from;
}

// A long recording's throws: one a slot of 60/N s, its first contact 0.5 s into the slot (the
// fall from the top of its flight takes up to 0.46 s) plus up to a third of the rest, taken
// away 0.1 s before the next slot; materials and anchors balanced over the throws.
void PlanTakes(const SynthOptions& o, const SessionPlan& plan, Rng* r, ClipPlan* c) {
  const double slot_s = 60.0 / o.events_per_minute;
  const int n = static_cast<int>(std::floor((o.duration_s - 0.5) / slot_s));
  std::vector<int> anchor_ids(plan.anchors.size());
  std::iota(anchor_ids.begin(), anchor_ids.end(), 0);
  const std::vector<std::string> materials = Balanced(n, o.materials, r);
  const std::vector<int> anchor_of = Balanced(n, anchor_ids, r);
  c->takes.reserve(static_cast<size_t>(n));
  for (int k = 0; k < n; ++k) {
    Take t;
    t.material = &MaterialByName(materials[static_cast<size_t>(k)]);
    const auto objects = ObjectsOf(t.material->name);
    t.object = objects[static_cast<size_t>(r->Int(0, static_cast<int>(objects.size()) - 1))];
    t.anchor = anchor_of[static_cast<size_t>(k)];
    const double t0 = k * slot_s;
    const double contact = t0 + 0.5 + r->Uniform(0, (slot_s - 0.5) / 3);
    t.t_end_s = t0 + slot_s - 0.1;
    t.trajectory = PlanTrajectory(o, plan.rig, plan.anchors[static_cast<size_t>(t.anchor)], *c,
                                  t.object, t.material, contact, t.t_end_s, r);
    c->takes.push_back(std::move(t));
    PlanEvents(o, plan.rig, c->takes.back().trajectory, c->takes.back().t_end_s, k, c);
    PlanTakeWindow(k, t0, t0 + slot_s, c);
  }
  if (c->takes.empty()) return;
  c->object = c->takes.front().object;  // what the clip-level fields of truth.json name
  c->material = c->takes.front().material;
  c->anchor = c->takes.front().anchor;
  c->trajectory = c->takes.front().trajectory;
}

// A long recording (SynthOptions::events_per_minute): the fixed camera, the throws, a sound
// distractor per throw at sound_distractor_prob within its slot, one visual distractor.
ClipPlan PlanLongClip(int i, const SynthOptions& o, const SessionPlan& plan, Rng r) {
  ClipPlan c;
  c.index = i;
  c.id = ClipId(i);
  c.temperature_c = r.Uniform(o.temperature_min_c, o.temperature_max_c);
  c.speed_of_sound_m_s = SpeedOfSound(c.temperature_c);
  c.t_hw_s = plan.t_hw_session_s + r.Uniform(-o.t_hw_jitter_s, o.t_hw_jitter_s);
  PlanFrames(o, &c);
  c.camera = FixedCamera(o, plan.rig);
  PlanTakes(o, plan, &r, &c);
  if (r.Bernoulli(o.visual_distractor_prob))
    c.visual = r.Bernoulli(0.5) ? VisualDistractor::kWalker : VisualDistractor::kBranch;
  c.visual_side = r.Bernoulli(0.5) ? 1.0 : -1.0;
  c.visual_phase = r.Uniform();
  c.visual_scale = r.Uniform(0.25, 0.5);
  const double slot_s = 60.0 / o.events_per_minute;
  for (const EventTruth& e : c.events) {
    if (e.index > 0 && c.events[static_cast<size_t>(e.index) - 1].take == e.take) continue;
    if (!r.Bernoulli(o.sound_distractor_prob)) continue;
    const double t0 = e.take * slot_s;
    PlanSoundDistractor(o, std::max(0.05, t0), std::min(o.duration_s - 0.1, t0 + slot_s), e,
                        c.MaterialOf(e), c.ObjectOf(e), &r, &c);
  }
  PlanNoise(o, &r, &c);
  return c;
}
}  // namespace

SessionPlan PlanSession(const SynthOptions& o) {
  o.Check();
  SessionPlan plan;
  Rng rng(o.seed);
  plan.rig = MakeRig(o);
  plan.t_hw_session_s = rng.Uniform(o.t_hw_min_s, o.t_hw_max_s);
  plan.anchors = PlanAnchors(o, plan.rig, &rng);
  const std::vector<std::string> materials = Balanced(o.clips, o.materials, &rng);
  std::vector<int> anchors(plan.anchors.size());
  std::iota(anchors.begin(), anchors.end(), 0);
  const std::vector<int> anchor_of = Balanced(o.clips, anchors, &rng);
  for (int i = 0; i < o.clips; ++i) {
    const Rng r = rng.Fork(1000 + static_cast<uint64_t>(i));
    plan.clips.push_back(o.events_per_minute > 0
                             ? PlanLongClip(i, o, plan, r)
                             : PlanClip(i, materials[static_cast<size_t>(i)],
                                        anchor_of[static_cast<size_t>(i)], o, plan, r));
  }
  if (!o.impacts_dir.empty()) {
    ImpactBankOptions bo;
    bo.dir = o.impacts_dir;
    bo.by_material = o.impacts_map;
    bo.onset_frac = o.impact_onset_frac;
    plan.impacts = std::make_shared<const ImpactBank>(ImpactBank::Load(bo));
    // A stream of its own: every other draw is the modal session's, so the same seed gives the
    // same scene, throws and noise with either sound.
    Rng draws = rng.Fork(0x1A7AC7ULL);
    for (ClipPlan& c : plan.clips) {
      for (EventTruth& e : c.events)
        e.recording = static_cast<int>(plan.impacts->Draw(c.MaterialOf(e).name, draws.Next()));
    }
  }
  return plan;
}

std::vector<int64_t> CocoRle(const cv::Mat& mask) {
  return CocoRle(mask, cv::Rect(0, 0, mask.cols, mask.rows), mask.size());
}

std::vector<int64_t> CocoRle(const cv::Mat& roi_mask, const cv::Rect& roi, const cv::Size& size) {
  return RleEncode(
      size.height, size.width,
      [&](int y, int x) {
        return y >= roi.y && y < roi.y + roi.height &&
               roi_mask.at<uint8_t>(y - roi.y, x - roi.x) != 0;
      },
      [&](int x) {
        return x < roi.x || x >= roi.x + roi.width;
      });  // whole columns outside the region
}

namespace {

// truth/<clip>_masks.json, or take k's truth/<clip>_t<k>_masks.json.
std::string MasksFile(const ClipPlan& c, int take) {
  return take < 0 ? "truth/" + c.id + "_masks.json"
                  : StrCat("truth/", c.id, "_", TakeId(take), "_masks.json");
}

struct ClipOutput {
  std::vector<json> event_boxes;  // bbox at frame_e per event
  cv::Point2d zed_pixel{-1, -1};
  cv::Point2d anchor_pixel{-1, -1};
};

// truth/<clip>_masks.json written as the frames are rendered (a long recording's frames do not
// wait in memory): the bytes json::dump() gives the whole document, keys in its sorted order.
class MasksWriter {
 public:
  MasksWriter(const fs::path& path, const std::string& clip, int width, int height)
      : file_(path), out_(file_.temp_path(), std::ios::binary), width_(width), height_(height) {
    if (!out_) throw Error(kComponent, StrCat(file_.temp_path().string(), ": cannot write"));
    std::string head =
        json({{"clip", clip},
              {"encoding", "COCO uncompressed RLE, column-major, first run is background"},
              {"format", "avd-masks"}})
            .dump();
    head.pop_back();  // the closing brace: "frames", "size" and "version" follow
    out_ << head << ",\"frames\":[";
  }
  void Add(const json& frame) {
    if (frames_++ > 0) out_ << ',';
    out_ << frame.dump();
  }
  void Commit() {
    out_ << "],\"size\":" << json::array({height_, width_}).dump() << ",\"version\":1}";
    out_.close();
    if (!out_) throw Error(kComponent, StrCat(file_.temp_path().string(), ": write failed"));
    file_.Commit();
  }

 private:
  AtomicFile file_;
  std::ofstream out_;
  int width_, height_;
  int64_t frames_ = 0;
};

media::ClipWriterOptions ClipWriterFor(const SynthOptions& o, int encoder_threads) {
  media::ClipWriterOptions w;
  w.width = o.width;
  w.height = o.height;
  w.video_time_base = {1, o.time_base_den};
  w.nominal_fps = o.fps;
  w.crf = o.crf;
  w.preset = o.preset;
  w.threads = encoder_threads;
  w.audio_codec = o.audio_codec == "aac"   ? media::AudioCodec::kAac
                  : o.audio_codec == "pcm" ? media::AudioCodec::kPcm16
                                           : media::AudioCodec::kPcmFloat;
  w.sample_rate_hz = o.sample_rate_hz;
  w.channels = 1;
  w.metadata = {{"com.apple.quicktime.make", "avd-synth"},
                {"com.apple.quicktime.model", "synthetic 240 fps camera"},
                {"com.apple.quicktime.software", VersionString()},
                {"creation_time", "2026-01-01T00:00:00.000000Z"}};
  return w;
}

ClipOutput WriteClip(ClipPlan* clip, const SessionPlan& plan, const SynthOptions& o,
                     const fs::path& stage, int encoder_threads) {
  ClipOutput out;
  const FrameRenderer renderer(*clip, plan.anchors, plan.rig);
  media::ClipWriter writer(stage / "clips" / (clip->id + ".mov"),
                           ClipWriterFor(o, encoder_threads));
  // A short clip's masks in one file; a long recording's per take, for the frames of its window
  // (the sequences avd-build cuts: parsing 100 MB of a 720p recording's masks for each would
  // not do).
  std::optional<MasksWriter> masks;
  if (clip->takes.empty()) masks.emplace(stage / MasksFile(*clip, -1), clip->id, o.width, o.height);
  size_t next_take = 0;
  // The boxes truth.json gives: each event's at its frame_e (not every frame's: a long
  // recording has 144K).
  std::map<size_t, json> boxes;
  for (const EventTruth& e : clip->events) boxes[static_cast<size_t>(e.frame_e)] = nullptr;
  for (size_t i = 0; i < clip->frame_ticks.size(); ++i) {
    if (next_take < clip->takes.size() &&
        static_cast<int>(i) == clip->takes[next_take].frame_from) {
      masks.emplace(stage / MasksFile(*clip, static_cast<int>(next_take)), clip->id, o.width,
                    o.height);
    }
    const RenderedFrame f = renderer.Render(i);
    writer.WriteVideoFrameTicks(f.bgr, clip->frame_ticks[i]);
    json fr = {{"index", i}, {"pts_s", clip->FramePts(i)}};
    if (!f.coverage.empty()) {
      cv::Mat roi_mask;
      cv::compare(f.coverage, 0.5, roi_mask, cv::CMP_GE);
      cv::Rect box = cv::boundingRect(roi_mask);
      if (box.area() > 0) {
        box += f.roi.tl();
        fr["bbox"] = {box.x, box.y, box.width, box.height};
        fr["area_px"] = cv::countNonZero(roi_mask);
        fr["rle"] = {{"size", {o.height, o.width}},
                     {"counts", CocoRle(roi_mask, f.roi, cv::Size(o.width, o.height))}};
        if (auto it = boxes.find(i); it != boxes.end()) it->second = fr["bbox"];
      }
    }
    if (masks) masks->Add(fr);
    if (!clip->takes.empty() && next_take < clip->takes.size() &&
        static_cast<int>(i) == clip->takes[next_take].frame_to) {
      masks->Commit();
      masks.reset();
      ++next_take;
    }
  }
  const ClipAudioOptions audio_options{
      o.sample_rate_hz,        o.audio_noise,    true, true, true, plan.impacts.get(),
      o.modal_attack_contacts, o.audible_band_hz};
  if (clip->takes.empty()) {
    writer.WriteAudio(RenderClipAudio(clip, audio_options));
  } else {  // a long recording's soundtrack, 10 s at a time
    RenderClipAudioBlocks(clip, audio_options, 10.0,
                          [&](const std::vector<float>& block) { writer.WriteAudio(block); });
  }
  writer.Finish();
  if (masks) masks->Commit();
  for (const EventTruth& e : clip->events)
    out.event_boxes.push_back(boxes.at(static_cast<size_t>(e.frame_e)));
  Eigen::Vector2d uv;
  const Anchor& anchor = plan.anchors[static_cast<size_t>(clip->anchor)];
  if (clip->camera.Project(anchor.contact_point_m, &uv)) out.anchor_pixel = {uv.x(), uv.y()};
  if (o.zed) {
    ZedOptions zo;
    zo.disparity_noise_px = o.zed_disparity_noise_px;
    const cv::Mat depth = RenderZedDepth(plan.anchors, plan.rig, zo, clip->texture_seed ^ 0x5EDULL);
    stereo::WriteDepthPng16(stage / "zed" / (clip->id + "_depth.png"), depth);
    if (plan.rig.zed.Project(anchor.contact_point_m, &uv)) out.zed_pixel = {uv.x(), uv.y()};
  }
  return out;
}

json CameraJson(const Camera& c) {
  return {{"width", c.width}, {"height", c.height}, {"fx_px", c.fx},
          {"fy_px", c.fy},    {"cx_px", c.cx},      {"cy_px", c.cy}};
}

}  // namespace

namespace {
// The events of one clip in truth.json (docs/synth.md), with whether each can be heard.
json TruthEventsJson(const SynthOptions& o, const SessionPlan& plan, const ClipPlan& c,
                     const ClipOutput& co) {
  json events = json::array();
  for (size_t k = 0; k < c.events.size(); ++k) {
    const EventTruth& e = c.events[k];
    json ev = {{"index", e.index},
               {"t_contact_s", e.t_contact_s},
               {"t_sound_s", e.t_sound_s},
               {"range_m", e.range_m},
               {"depth_m", e.depth_m},
               {"contact_point_m", Vec(e.point_m)},
               {"impact_speed_m_s", e.impact_speed_m_s},
               {"comes_to_rest", e.comes_to_rest},
               {"frame_e", e.frame_e},
               {"frame_s", e.frame_s},
               {"t_frame_e_s", c.FramePts(static_cast<size_t>(e.frame_e))},
               {"t_frame_s_s", c.FramePts(static_cast<size_t>(e.frame_s))},
               {"sound_peak", e.peak_level},
               {"sound_seed", e.sound_seed}};
    if (e.recording >= 0) {
      const RecordedImpact& r = plan.impacts->recordings()[static_cast<size_t>(e.recording)];
      ev["sound_file"] = r.name;
    }
    if (o.audio_drift_ppm != 0) ev["t_sound_undrifted_s"] = e.t_sound_undrifted_s;
    if (e.take >= 0) {  // a long recording: what this throw was, and where
      ev["take"] = e.take;
      ev["object"] = c.ObjectOf(e).id;
      ev["material"] = c.MaterialOf(e).name;
      ev["anchor"] = plan.anchors[static_cast<size_t>(c.AnchorOf(e))].id;
    }
    // Whether the impact can be heard at all: its peak over the noise RMS. Inaudible events are
    // real contacts, but no method can time their sound; scores keep them apart.
    // (-120 dB for a contact that makes no sound: no fall speed, or heard after the clip ends.)
    const double snr_db = c.noise_rms <= 0   ? 120.0
                          : e.peak_level > 0 ? 20 * std::log10(e.peak_level / c.noise_rms)
                                             : -120.0;
    ev["snr_db"] = snr_db;
    // In the detector's band, against everything else the track holds before it (a foam hit's
    // modes under the 300 Hz high-pass, a bounce under its own earlier ring), where measured.
    const bool band = o.audible_band_hz > 0 && std::isfinite(e.band_snr_db);
    if (band) ev["snr_band_db"] = e.band_snr_db;
    if (band && std::isfinite(e.band_audible_lag_s))
      ev["band_audible_lag_ms"] = e.band_audible_lag_s * 1e3;
    ev["audible"] = (band ? e.band_snr_db : snr_db) >= o.audible_snr_db;
    ev["bbox_e"] = co.event_boxes[k].is_null() ? json(nullptr) : co.event_boxes[k];
    events.push_back(ev);
  }
  return events;
}

// A long recording's throws in session.json (what a person notes while filming, or marks in an
// editor afterwards): each one's window on the recording's video clock (the first and last
// frame's PTS), what was thrown and where; avd-build makes a sequence of each.
json ManifestTakesJson(const SessionPlan& plan, const ClipPlan& c) {
  json takes = json::array();
  for (size_t k = 0; k < c.takes.size(); ++k) {
    const Take& t = c.takes[k];
    const Anchor& a = plan.anchors[static_cast<size_t>(t.anchor)];
    json j = {{"id", TakeId(static_cast<int>(k))},
              {"t_from_s", c.FramePts(static_cast<size_t>(t.frame_from))},
              {"t_to_s", c.FramePts(static_cast<size_t>(t.frame_to))},
              {"object", t.object->id},
              {"material", t.material->name},
              {"anchor", a.id}};
    Eigen::Vector2d uv;
    if (c.camera.Project(a.contact_point_m, &uv)) j["anchor_pixel"] = {uv.x(), uv.y()};
    takes.push_back(j);
  }
  return takes;
}

// The takes in truth.json: their windows in frames, and each one's masks file.
json TruthTakesJson(const ClipPlan& c) {
  json takes = json::array();
  for (size_t k = 0; k < c.takes.size(); ++k) {
    const Take& t = c.takes[k];
    takes.push_back({{"id", TakeId(static_cast<int>(k))},
                     {"index", k},
                     {"frame_from", t.frame_from},
                     {"frame_to", t.frame_to},
                     {"t_end_s", t.t_end_s},
                     {"masks_file", MasksFile(c, static_cast<int>(k))}});
  }
  return takes;
}

// A clip in session.json: what the recording person notes (file, object, anchor, camera).
json ManifestClipJson(const SynthOptions& o, const SessionPlan& plan, const ClipPlan& c,
                      const ClipOutput& co) {
  json clip = {{"id", c.id},
               {"path", "clips/" + c.id + ".mov"},
               {"object", c.object->id},
               {"material", c.material->name},
               {"anchor", plan.anchors[static_cast<size_t>(c.anchor)].id},
               {"temperature_c", c.temperature_c},
               {"camera", CameraJson(c.camera)},
               {"lidar_to_camera", Extrinsic(c.camera.r_cw, c.camera.center_w)}};
  if (co.anchor_pixel.x >= 0) clip["anchor_pixel"] = {co.anchor_pixel.x, co.anchor_pixel.y};
  if (!c.takes.empty()) clip["takes"] = ManifestTakesJson(plan, c);
  if (o.zed) {
    clip["zed"] = {{"depth", "zed/" + c.id + "_depth.png"}};
    if (co.zed_pixel.x >= 0) clip["zed"]["pixel"] = {co.zed_pixel.x, co.zed_pixel.y};
  }
  return clip;
}

// A clip in truth.json: everything the generator knows of it.
json TruthClipJson(const SynthOptions& o, const SessionPlan& plan, const ClipPlan& c,
                   const ClipOutput& co) {
  json sounds = json::array();
  for (const SoundDistractor& d : c.sounds)
    sounds.push_back({{"kind", d.kind}, {"t_s", d.t_s}, {"peak", d.level}});
  const char* visual = c.visual == VisualDistractor::kWalker   ? "walker"
                       : c.visual == VisualDistractor::kBranch ? "branch"
                                                               : "none";
  json clip = {{"id", c.id},
               {"file", "clips/" + c.id + ".mov"},
               {"object", c.object->id},
               {"shape", ShapeName(*c.object)},
               {"object_size_m", Vec(c.object->parts[0].size_m)},
               {"parts", PartsJson(*c.object)},
               {"material", c.material->name},
               {"anchor", plan.anchors[static_cast<size_t>(c.anchor)].id},
               {"temperature_c", c.temperature_c},
               {"speed_of_sound_m_s", c.speed_of_sound_m_s},
               {"t_hw_s", c.t_hw_s},
               {"audio_drift_ppm", o.audio_drift_ppm},
               {"fps", o.fps},
               {"time_base", StrCat("1/", c.time_base_den)},
               {"frames", c.frame_ticks.size()},
               {"exposure_s", c.exposure_s},
               {"rolling_shutter_readout_s", c.readout_s},
               {"zoom", c.zoom},
               {"camera", CameraJson(c.camera)},
               {"lidar_to_camera", Extrinsic(c.camera.r_cw, c.camera.center_w)},
               {"noise_rms", c.noise_rms},
               {"reverb", c.reverb},
               {"distractors", {{"visual", visual}, {"sounds", sounds}}},
               {"events", TruthEventsJson(o, plan, c, co)}};
  // A long recording's masks are per take (WriteClip).
  if (c.takes.empty())
    clip["masks_file"] = MasksFile(c, -1);
  else
    clip["takes"] = TruthTakesJson(c);
  return clip;
}

// session.json: what a person writes after a day of recording (design §4).
json SessionJson(const SynthOptions& o, const SessionPlan& plan,
                 const std::vector<ClipOutput>& outputs) {
  const Rig& rig = plan.rig;
  json anchors = json::array();
  for (const Anchor& a : plan.anchors) {
    anchors.push_back({{"id", a.id},
                       {"lidar", "lidar/scan_000.lvx"},
                       {"marker_hint_m", Vec(a.hint_m)},
                       {"contact_offset_m", Vec(a.contact_point_m - a.marker.center_m)},
                       {"marker",
                        {{"width_m", a.marker.width_m},
                         {"height_m", a.marker.height_m},
                         {"min_reflectivity", 150}}}});
  }
  json clips = json::array();
  for (size_t i = 0; i < plan.clips.size(); ++i)
    clips.push_back(ManifestClipJson(o, plan, plan.clips[i], outputs[i]));
  return {{"format", "avd-session"},
          {"version", 1},
          {"name", StrCat("synth-seed", o.seed)},
          {"device",
           {{"make", "avd-synth"},
            {"model", "synthetic 240 fps camera"},
            {"rolling_shutter_readout_s", o.readout_s}}},
          {"temperature_c", 20.0},
          {"materials", o.materials},
          {"rig",
           {{"lidar", {{"model", "Livox Mid-70"}, {"height_m", rig.lidar_height_m}}},
            {"lidar_to_camera", Extrinsic(PhoneBaseRotation(), rig.phone_m)},
            {"lidar_to_zed", Extrinsic(rig.zed.r_cw, rig.zed.center_w)},
            {"zed",
             {{"model", "ZED 2"},
              {"baseline_m", rig.zed_baseline_m},
              {"camera", CameraJson(rig.zed)}}}}},
          {"anchors", anchors},
          {"clips", clips},
          {"truth", "truth.json"}};
}

// Where the impact sounds came from: the modal synthesis, or the recordings with their hashes and
// onset truths (each event's sound_file names one).
json ImpactsJson(const SynthOptions& o, const SessionPlan& plan) {
  if (!plan.impacts) return {{"source", "modal"}, {"attack_contacts", o.modal_attack_contacts}};
  json files = json::array();
  for (const RecordedImpact& r : plan.impacts->recordings()) {
    files.push_back({{"file", r.name},
                     {"sha256", r.sha256},
                     {"sample_rate_hz", r.rate_hz},
                     {"onset_in_file_s", r.onset_s}});
  }
  return {{"source", "recordings"},
          {"dir", o.impacts_dir},
          {"onset_rule", StrCat("first sample over ", o.impact_onset_frac, " of the peak")},
          {"files", std::move(files)}};
}

// truth.json: the generator, its conventions, the session's t_hw, the anchors, every clip.
json TruthJson(const SynthOptions& o, const SessionPlan& plan,
               const std::vector<ClipOutput>& outputs) {
  const Rig& rig = plan.rig;
  json truth_clips = json::array();
  for (size_t i = 0; i < plan.clips.size(); ++i)
    truth_clips.push_back(TruthClipJson(o, plan, plan.clips[i], outputs[i]));
  return {
      {"format", "avd-truth"},
      {"version", 1},
      {"generator",
       {{"tool", "avd-synth"}, {"version", VersionString()}, {"config", SynthConfigJson(o)}}},
      {"conventions",
       {{"clock", "seconds on each stream's container clock; frame PTS are mid-exposure"},
        {"t_sound_s", "t_contact_s + range_m * (1/v - 1/c) + t_hw_s, v = 331.3*sqrt(1 + T/273.15)"},
        {"frames", "frame_e: last frame with PTS <= t_contact_s; frame_s = frame_e + 1"},
        {"frames_world",
         "lidar frame: x forward, y left, z up; camera: x right, y down, z forward"}}},
      {"session",
       {{"t_hw_s", plan.t_hw_session_s},
        {"t_hw_jitter_s", o.t_hw_jitter_s},
        {"lidar_height_m", rig.lidar_height_m}}},
      {"anchors",
       [&] {
         json a = json::array();
         for (const Anchor& an : plan.anchors) {
           a.push_back({{"id", an.id},
                        {"contact_point_m", Vec(an.contact_point_m)},
                        {"marker_center_m", Vec(an.marker.center_m)},
                        {"range_m", (an.contact_point_m - rig.phone_m).norm()}});
         }
         return a;
       }()},
      {"impacts", ImpactsJson(o, plan)},
      {"clips", truth_clips}};
}

// The clips, on the pool; one clip that cannot be written fails the session (a session is
// generated whole).
std::vector<ClipOutput> WriteClips(SessionPlan& plan, const SynthOptions& o,
                                   const fs::path& stage) {
  // One encoder thread per clip: x264 output then depends on nothing but the inputs, and the
  // clips are parallel anyway.
  const int encoder_threads = 1;
  std::vector<ClipOutput> outputs(plan.clips.size());
  Progress progress("avd-synth: clips", o.clips, o.progress && StderrIsTerminal());
  ParallelFor(
      plan.clips.size(), {.jobs = o.jobs},
      [&](size_t i) { outputs[i] = WriteClip(&plan.clips[i], plan, o, stage, encoder_threads); },
      [&](size_t) { progress.Advance(); });
  progress.Finish();
  return outputs;
}

// The lidar scan of the whole scene: every anchor's marker.
void WriteLidar(const SessionPlan& plan, const SynthOptions& o, const fs::path& stage) {
  LidarScanOptions lo;
  lo.duration_s = o.lidar_scan_s;
  lo.range_noise_m = o.lidar_range_noise_m;
  lidar::LvxDevice dev;
  dev.lidar_sn = "3GGDJ6K00100101";
  dev.type = 6;  // Mid-70
  lidar::WriteLvx(stage / "lidar" / "scan_000.lvx", {dev},
                  ScanLidar(plan.anchors, plan.rig, lo, o.seed ^ 0x11DA5ULL));
}

// What is written is checked, not what is in memory: a NaN or an infinity is a number here but
// null in the file.
void WriteChecked(const fs::path& path, const json& doc, const char* schema, const char* what) {
  const std::string text = doc.dump(2) + "\n";
  avd::json::Validate(json::parse(text), avd::json::Schema(schema), what);
  WriteFileAtomic(path, text);
}
}  // namespace

SynthSummary GenerateSession(const SynthOptions& o) {
  const auto start = std::chrono::steady_clock::now();
  o.Check();
  std::error_code ec;
  // A session is recognised by its truth.json (generator avd-synth): --force replaces only that,
  // never a recorded session or a user's folder.
  static const OutputKind kSession{"avd-synth", "session", "truth.json", "avd-truth",
                                   "/generator/tool"};
  std::vector<fs::path> inputs = o.also_read;
  if (!o.impacts_dir.empty()) inputs.emplace_back(o.impacts_dir);
  const OutputTarget target(o.out_dir, kSession, inputs);
  const fs::path& out = target.path();
  if (fs::exists(out, ec) && !fs::is_empty(out, ec) && !o.force) {
    throw Error(kComponent,
                StrCat(o.out_dir.string(), ": exists and is not empty (use --force to replace it)"),
                ErrorKind::kUsage);
  }
  SessionPlan plan = PlanSession(o);
  RemoveStaleStages(out);
  const fs::path stage = StagingPath(out);
  fs::remove_all(stage, ec);
  for (const char* sub : {"clips", "lidar", "zed", "truth"}) fs::create_directories(stage / sub);
  std::vector<ClipOutput> outputs;
  try {
    outputs = WriteClips(plan, o, stage);
  } catch (...) {
    fs::remove_all(stage, ec);
    throw;
  }
  WriteLidar(plan, o, stage);
  WriteChecked(stage / "session.json", SessionJson(o, plan, outputs), "session",
               "session.json (generated)");
  WriteChecked(stage / "truth.json", TruthJson(o, plan, outputs), "truth",
               "truth.json (generated)");
  // Into place: an interrupted run leaves any previous session as it was.
  SwapDirectoryInto(stage, out);
  SynthSummary s;
  s.out_dir = out;
  s.clips = o.clips;
  for (const ClipPlan& c : plan.clips) s.events += static_cast<int>(c.events.size());
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return s;
}

}  // namespace avd::synth
