// The build's plan (docs/dataset.md): every clip of every session, its anchor and geometry from
// the lidar, its split, and the ZED baseline.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <set>

#include "libavd/core/air.h"
#include "libavd/core/error.h"
#include "libavd/core/format.h"
#include "libavd/core/hash.h"
#include "libavd/core/json.h"
#include "libavd/core/log.h"
#include "libavd/core/paths.h"
#include "libavd/core/stats.h"
#include "libavd/dataset/build_internal.h"
#include "libavd/lidar/cloud.h"
#include "libavd/media/video_reader.h"
#include "libavd/stereo/depth_map.h"

namespace fs = std::filesystem;

namespace avd::dataset::build_detail {
namespace {
const double kNaN = std::numeric_limits<double>::quiet_NaN();
}  // namespace

namespace {
struct AnchorResult {
  bool ok = false;
  std::string error;
  Eigen::Vector3d contact = Eigen::Vector3d::Zero();
  double sigma_m = 0;
  int points = 0;
  std::string method;
};

std::string SeqId(const Session& s, const ClipSpec& c) { return s.name + "." + c.id; }

std::map<std::string, AnchorResult> ResolveAnchors(
    const Session& s, const BuildOptions& o, std::map<std::string, lidar::Cloud::Ptr>* clouds) {
  std::map<std::string, AnchorResult> out;
  for (const AnchorSpec& a : s.anchors) {
    AnchorResult r;
    try {
      if (a.position_m) {
        r.contact = *a.position_m;
        r.method = "given";
        r.ok = true;
      } else {
        const std::string key = a.lidar->string();
        if (!clouds->count(key)) (*clouds)[key] = lidar::ReadPointCloud(*a.lidar);
        lidar::MarkerOptions mo = o.marker;
        if (a.min_reflectivity >= 0) mo.min_reflectivity = a.min_reflectivity;
        const lidar::MarkerFit fit = lidar::FindMarker(*(*clouds)[key], *a.hint_m, mo);
        r.contact = fit.centroid + a.contact_offset_m;
        r.sigma_m = fit.centroid_sigma_m;
        r.points = fit.points;
        r.method = "marker";
        r.ok = true;
      }
    } catch (const Error& e) {
      r.error = StrCat("anchor ", a.id, ": ", e.what());
    }
    out[a.id] = r;
  }
  return out;
}

// Range, depth and the ZED baseline of one clip; an error string when they cannot be had.
void Geometry(const Session& s, const ClipSpec& c, const AnchorResult& a, const BuildOptions& o,
              Seq* q) {
  if (!a.ok) {
    q->geometry_error = a.error;
    return;
  }
  const std::optional<Extrinsic> ext = c.lidar_to_camera ? c.lidar_to_camera : s.lidar_to_camera;
  if (!ext) {
    q->geometry_error =
        "no lidar_to_camera extrinsics (rig or clip): the phone's position is unknown";
    return;
  }
  const Eigen::Vector3d cam = ext->Center();
  const double range = (a.contact - cam).norm();
  double depth = kNaN;
  if (c.lidar_to_camera) {
    depth = c.lidar_to_camera->Apply(a.contact).z();
  } else if (c.anchor_pixel && c.camera) {
    const double x = (c.anchor_pixel->x() - c.camera->cx) / c.camera->fx;
    const double y = (c.anchor_pixel->y() - c.camera->cy) / c.camera->fy;
    depth = range / std::sqrt(1 + x * x + y * y);
  } else {
    depth = ext->Apply(a.contact).z();
  }
  json& at = q->attrs;
  at["range_m"] = range;
  at["range_sigma_m"] = a.sigma_m;
  at["depth_m"] = depth;
  at["anchor_method"] = a.method;
  at["anchor_points"] = a.points;
  at["contact_point_m"] = json::array({a.contact.x(), a.contact.y(), a.contact.z()});
  q->bin = RangeBins(o.bins_m, kComponent).NameOf(range);
  at["distance_bin"] = q->bin;
}
}  // namespace

// The stereo baseline (paper Table III): the ZED's depth at the anchor's ZED pixel, and the
// range from the phone that it implies. Decoding the PNG is per clip, so workers do it. A baseline
// the manifest asks for but that cannot be had is never dropped silently: its reason goes into
// q->zed_missing (the card's zed_missing list, and a warning).
void ZedBaseline(const Session& s, const ClipSpec& c, const BuildOptions& o, Seq* q) {
  json& at = q->attrs;
  double zed_depth = kNaN, zed_range = kNaN, zed_spread = kNaN;
  int zed_valid = 0;
  const std::optional<Extrinsic> ext = c.lidar_to_camera ? c.lidar_to_camera : s.lidar_to_camera;
  if (c.zed_depth) {
    try {
      if (!c.zed_pixel) throw Error(kComponent, "the manifest gives no zed/pixel for the anchor");
      const cv::Mat d = stereo::ReadDepthMap(*c.zed_depth, c.zed_pfm_unit_m);
      const double u = c.zed_pixel->x(), v = c.zed_pixel->y();
      if (!(u >= -0.5 && v >= -0.5 && u < d.cols - 0.5 && v < d.rows - 0.5)) {
        throw Error(kComponent, StrCat(c.zed_depth->string(), ": zed/pixel (", u, ", ", v,
                                       ") lies outside its ", d.cols, "x", d.rows, " depth map"));
      }
      const stereo::DepthSample smp = stereo::SampleDepth(d, u, v, o.zed_window_px);
      if (smp.valid == 0) {
        throw Error(kComponent, StrCat(c.zed_depth->string(), ": no valid depth within ",
                                       o.zed_window_px, " px of zed/pixel (", u, ", ", v, ")"));
      }
      zed_depth = smp.depth_m;
      zed_spread = smp.spread_m;
      zed_valid = smp.valid;
      const json& rig = s.manifest.value("rig", json::object());
      if (!ext || !s.lidar_to_zed || !rig.contains("zed") || !rig["zed"].contains("camera")) {
        throw Error(kComponent,
                    "the rig gives no lidar_to_zed extrinsics or no zed/camera intrinsics: the ZED "
                    "depth cannot be "
                    "turned into a range from the phone");
      }
      const json& k = rig["zed"]["camera"];
      const Eigen::Vector3d p_zed(
          zed_depth * (u - k["cx_px"].get<double>()) / k["fx_px"].get<double>(),
          zed_depth * (v - k["cy_px"].get<double>()) / k["fy_px"].get<double>(), zed_depth);
      const Eigen::Vector3d p_lidar =
          s.lidar_to_zed->rotation.transpose() * (p_zed - s.lidar_to_zed->translation_m);
      zed_range = (p_lidar - ext->Center()).norm();
    } catch (const Error& e) {
      at["zed_error"] = e.what();
      q->zed_missing = e.what();
    }
  }
  at["zed_depth_m"] = avd::json::NumberOrNull(zed_depth);
  at["zed_range_m"] = avd::json::NumberOrNull(zed_range);
  at["zed_spread_m"] = avd::json::NumberOrNull(zed_spread);
  at["zed_valid_px"] = zed_valid;
}

namespace {
// The sequence of clip c (or of one of its takes: c is then the take's own spec) with what the
// manifest and the lidar say of it.
Seq ClipSeq(size_t order, const Session& s, const ClipSpec& c,
            const std::map<std::string, AnchorResult>& anchors, const BuildOptions& o) {
  Seq q;
  q.order = order;
  q.id = SeqId(s, c);
  q.session = &s;
  q.clip = &c;
  json& at = q.attrs;
  at["id"] = q.id;
  at["session"] = s.name;
  at["clip"] = c.id;
  at["source"] = s.name + "/" + c.path_rel;
  at["material"] = c.material;
  at["object"] = c.object;
  at["anchor"] = c.anchor;
  at["temperature_c"] = c.temperature_c;
  at["speed_of_sound_m_s"] = SpeedOfSound(c.temperature_c);
  at["device_make"] = c.device_make;
  at["device_model"] = c.device_model;
  if (c.camera) {
    // The phone's intrinsics in source pixels: with crop_x/y and scale they place the
    // stored frames' rays (the pipeline's range prior from the object's apparent size).
    at["camera_fx_px"] = c.camera->fx;
    at["camera_fy_px"] = c.camera->fy;
    at["camera_cx_px"] = c.camera->cx;
    at["camera_cy_px"] = c.camera->cy;
  }
  q.bin = "unknown";
  Geometry(s, c, anchors.at(c.anchor), o, &q);
  return q;
}

// Take t of recording c as a clip of its own: its object, material, anchor and pixel.
ClipSpec TakeClip(const ClipSpec& c, const TakeSpec& t) {
  ClipSpec tc = c;
  tc.takes.clear();
  tc.object = t.object;
  tc.material = t.material;
  tc.anchor = t.anchor;
  tc.anchor_pixel = t.anchor_pixel;
  return tc;
}

// A long recording that lists no takes cut into windows (BuildOptions::cutter) as takes w000,
// w001, ...; nullopt for a clip no longer than cut_after_s (or whose frames cannot be read: its
// entry says why). Windows that overlap (a run of sounds longer than one window) share no
// frame: each starts after the one before ends. None, with `error` saying why, when the cutter
// fails or finds nothing: the clip is rejected, the build goes on.
std::optional<std::vector<TakeSpec>> CutRecording(const ClipSpec& c, const BuildOptions& o,
                                                  std::string* error) {
  if (!o.cutter || o.cut_after_s <= 0) return std::nullopt;
  std::vector<media::FrameTimestamp> stamps;
  try {
    // The header first: a short clip's packets are not read twice.
    const double stated_s = media::ContainerVideoDurationS(c.path.string());
    if (stated_s > 0 && stated_s <= o.cut_after_s) return std::nullopt;
    stamps = media::ScanVideoTimestamps(c.path.string());
  } catch (const Error&) {
    return std::nullopt;
  }
  if (stamps.size() < 2 || stamps.back().pts_s - stamps.front().pts_s <= o.cut_after_s)
    return std::nullopt;
  std::vector<std::pair<double, double>> windows;
  try {
    windows = o.cutter.cut(c.path, c.temperature_c);
  } catch (const Error& e) {
    *error = StrCat("cutting it into windows around its sounds (", o.cutter.name, "): ", e.what());
    return std::vector<TakeSpec>{};
  }
  std::vector<TakeSpec> takes;
  double last_to_s = stamps.front().pts_s - 1;
  for (auto [from_s, to_s] : windows) {
    // past the frame the window before ends on (frames match to within 0.25 ms)
    from_s = std::max(from_s, last_to_s + 0.5e-3);
    // On the frames, as a manifest's windows are: the first frame at or after, the last before.
    const auto at = [](const media::FrameTimestamp& f, double t) { return f.pts_s < t; };
    const auto lo = std::lower_bound(stamps.begin(), stamps.end(), from_s, at);
    const auto hi = std::lower_bound(lo, stamps.end(), to_s + 1e-9, at);
    if (hi - lo < 2) continue;
    TakeSpec t;
    char id[32];
    std::snprintf(id, sizeof(id), "w%03zu", takes.size());
    t.id = id;
    t.t_from_s = lo->pts_s;
    t.t_to_s = (hi - 1)->pts_s;
    t.object = c.object;
    t.material = c.material;
    t.anchor = c.anchor;
    t.anchor_pixel = c.anchor_pixel;
    takes.push_back(t);
    last_to_s = t.t_to_s;
  }
  if (takes.empty()) {
    *error = StrCat("longer than takes.cut_after_s (", o.cut_after_s,
                    " s) and no candidate sound in it: no window to cut (list its takes in "
                    "session.json)");
  }
  LogInfo(kComponent,
          StrCat(c.path.string(), ": ", Fixed(stamps.back().pts_s - stamps.front().pts_s, 1),
                 " s and no takes listed: cut into ", takes.size(),
                 " window(s) around its candidate sounds (", o.cutter.name, ")"));
  return takes;
}

// truth.json's take `id` of a clip (its window in frames and its masks), or none.
const json* TruthTake(const json* truth_clip, const std::string& id) {
  if (!truth_clip || !truth_clip->contains("takes")) return nullptr;
  for (const json& t : (*truth_clip)["takes"])
    if (t["id"] == id) return &t;
  return nullptr;
}
}  // namespace

Plan MakePlan(const BuildOptions& o) {
  Plan p;
  std::set<std::string> names;
  std::map<fs::path, fs::path> given;  // real folder -> as given
  for (const fs::path& dir : o.sessions) {
    std::error_code ec;
    const fs::path real = fs::weakly_canonical(fs::absolute(dir), ec);
    if (const auto [it, fresh] = given.emplace(real, dir); !fresh) {
      throw Error(
          kComponent,
          StrCat("--session ", dir.string(), " is given twice",
                 it->second == dir ? std::string() : StrCat(" (also as ", it->second.string(), ")"),
                 ": its clips would be in the dataset twice, perhaps in train and in test"),
          ErrorKind::kUsage);
    }
    Session s = LoadSession(dir);
    std::string name = s.name;
    for (int k = 2; names.count(name); ++k) name = StrCat(s.name, "-", k);
    s.name = name;
    names.insert(name);
    p.sessions.push_back(std::move(s));
  }
  std::string key_text = BuildConfigJson(o).dump();
  std::map<std::string, lidar::Cloud::Ptr> clouds;
  for (const Session& s : p.sessions) {
    key_text += s.name + s.manifest_sha256 + s.truth_sha256;
    const auto anchors = ResolveAnchors(s, o, &clouds);
    std::map<std::string, const json*> truth_by_clip;
    if (s.truth) {
      for (const json& tc : (*s.truth)["clips"]) truth_by_clip[tc["id"].get<std::string>()] = &tc;
    }
    for (const ClipSpec& listed : s.clips) {
      const auto truth = truth_by_clip.find(listed.id);
      const json* truth_clip = truth == truth_by_clip.end() ? nullptr : truth->second;
      const ClipSpec* clip = &listed;
      if (listed.takes.empty()) {
        std::string cut_error;
        std::optional<std::vector<TakeSpec>> cut = CutRecording(listed, o, &cut_error);
        if (!cut || cut->empty()) {  // a short clip, or one rejected with the reason
          p.seqs.push_back(ClipSeq(p.seqs.size(), s, listed, anchors, o));
          p.seqs.back().truth_clip = truth_clip;
          if (cut) p.seqs.back().geometry_error = StrCat(listed.path.string(), ": ", cut_error);
          continue;
        }
        ClipSpec& whole = p.take_clips.emplace_back(listed);
        whole.takes = std::move(*cut);
        clip = &whole;
        // The windows are the plan: shards of one build must agree on them.
        key_text += StrCat(o.cutter.name, o.cutter.version);
        for (const TakeSpec& t : whole.takes) key_text += StrCat(" ", t.t_from_s, "-", t.t_to_s);
      }
      const ClipSpec& c = *clip;
      Recording& rec = p.recordings.emplace_back();
      rec.clip = &c;
      for (const TakeSpec& t : c.takes) {
        const ClipSpec& tc = p.take_clips.emplace_back(TakeClip(c, t));
        Seq q = ClipSeq(p.seqs.size(), s, tc, anchors, o);
        q.id = StrCat(SeqId(s, c), ".", t.id);
        q.attrs["id"] = q.id;
        q.attrs["take"] = t.id;
        q.attrs["t_from_s"] = t.t_from_s;
        q.attrs["t_to_s"] = t.t_to_s;
        q.take = &t;
        q.recording = &rec;
        q.truth_clip = truth_clip;
        q.truth_take = TruthTake(truth_clip, t.id);
        p.seqs.push_back(std::move(q));
      }
    }
  }
  std::vector<SplitUnit> units;
  for (const Seq& q : p.seqs) {
    const std::string group = o.split.by == SplitBy::kObject ? q.clip->object : q.session->name;
    units.push_back({q.id, group, q.clip->material + "/" + q.bin});
  }
  const auto splits = AssignSplits(units, o.split);
  for (size_t i = 0; i < p.seqs.size(); ++i) {
    p.seqs[i].split = splits[i];
    p.seqs[i].attrs["split"] = SplitName(splits[i]);
  }
  p.key = Sha256Hex(key_text);
  return p;
}

}  // namespace avd::dataset::build_detail
