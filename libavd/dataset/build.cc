#include "libavd/dataset/build.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <set>
#include <thread>

#include "libavd/core/air.h"
#include "libavd/core/error.h"
#include "libavd/core/hash.h"
#include "libavd/core/json.h"
#include "libavd/core/log.h"
#include "libavd/core/parallel.h"
#include "libavd/core/paths.h"
#include "libavd/core/progress.h"
#include "libavd/core/rle.h"
#include "libavd/core/stats.h"
#include "libavd/core/version.h"
#include "libavd/dataset/event_record.h"
#include "libavd/dataset/h5.h"
#include "libavd/dataset/manifest.h"
#include "libavd/lidar/cloud.h"
#include "libavd/media/audio_reader.h"
#include "libavd/media/video_reader.h"
#include "libavd/stereo/depth_map.h"

namespace fs = std::filesystem;

namespace avd::dataset {
using nlohmann::json;
namespace {
constexpr const char* kComponent = "dataset.build";
constexpr int kEntryFormat =
    2;  // bump when the cached entry layout or its pixels change (2: RGB from swscale)
const double kNaN = std::numeric_limits<double>::quiet_NaN();

// ----------------------------------------------------------------------------------------
// Plan: every raw sequence of every session, with its split and ground truth.

struct Seq {
  size_t order = 0;  // global position: sessions in the given order, clips in manifest order
  std::string id;
  const Session* session = nullptr;
  const ClipSpec* clip = nullptr;
  Split split = Split::kTrain;
  std::string bin;
  json attrs = json::object();  // written on /sequences/<id>
  json events = json::array();
  std::string geometry_error;  // non-empty: the clip is rejected
  std::string zed_missing;     // why the ZED baseline the manifest asks for could not be had
  const json* truth_clip = nullptr;
};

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

struct Plan {
  std::vector<Session> sessions;
  std::vector<Seq> seqs;
  std::string key;  // identifies sessions + config, so shards of different builds never mix
  json sources = json::array();
};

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
    for (const ClipSpec& c : s.clips) {
      Seq q;
      q.order = p.seqs.size();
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
      q.bin = "unknown";
      const auto it = anchors.find(c.anchor);
      Geometry(s, c, it->second, o, &q);
      if (auto t = truth_by_clip.find(c.id); t != truth_by_clip.end()) q.truth_clip = t->second;
      p.seqs.push_back(std::move(q));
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

// ----------------------------------------------------------------------------------------
// Entries: the decoded media of one clip, cached by content.

cv::Rect CropFor(const ClipSpec& c, int w, int h, const FrameOptions& f) {
  if (f.crop_width <= 0 || f.crop_height <= 0 || f.crop_width >= w || f.crop_height >= h) {
    return cv::Rect(0, 0, w, h);
  }
  double cx = 0.5 * w, ay = 0.5 * h + (f.anchor_y_frac - 0.5) * f.crop_height;
  if (c.anchor_pixel) {
    cx = c.anchor_pixel->x();
    ay = c.anchor_pixel->y();
  }
  int x = static_cast<int>(std::lround(cx - 0.5 * f.crop_width));
  int y = static_cast<int>(std::lround(ay - f.anchor_y_frac * f.crop_height));
  x = std::clamp(x, 0, w - f.crop_width) & ~1;  // even: 4:2:0 chroma stays aligned
  y = std::clamp(y, 0, h - f.crop_height) & ~1;
  return cv::Rect(x, y, f.crop_width, f.crop_height);
}

json FrameOptionsJson(const FrameOptions& f) {
  return {{"crop", {f.crop_width, f.crop_height}},
          {"anchor_y_frac", f.anchor_y_frac},
          {"scale", f.scale}};
}

// Decodes the part inside `crop` of a full-frame COCO RLE mask (column-major runs starting
// with background) into a 0/1 image of the crop's size.
cv::Mat DecodeRleCrop(const json& rle, const cv::Rect& crop) {
  cv::Mat m = cv::Mat::zeros(crop.height, crop.width, CV_8U);
  RleForEachSet(rle["counts"].get<std::vector<int64_t>>(), rle["size"][0].get<int64_t>(),
                rle["size"][1].get<int64_t>(), [&](int y, int x) {
                  const int cx = x - crop.x, cy = y - crop.y;
                  if (cx >= 0 && cy >= 0 && cx < crop.width && cy < crop.height)
                    m.at<uint8_t>(cy, cx) = 1;
                });
  return m;
}

struct EntryInfo {
  cv::Rect crop;
  int out_w = 0, out_h = 0;
  int source_w = 0, source_h = 0;
};

// Writes the entry file: video [T,H,W,3] RGB, video_pts [T], audio [N], masks [T,H,W] when the
// truth has them; attributes with the media facts.
// Rejects a clip whose decoder reported more damage than the build allows (flipped bits, a cut
// in the data): its frames hold invented pixels and its ranges would be silently wrong.
void CheckDecodeDamage(const std::string& clip, const media::DecodeDamage& d, int max_errors) {
  if (d.total() <= max_errors) return;
  throw Error(kComponent,
              StrCat(clip, ": damaged data: the decoder concealed errors in ", d.damaged_frames,
                     " frame(s) and refused ", d.refused_packets, " packet(s) (first: ", d.first,
                     "); the build allows ", max_errors, " (decode.max_errors in build.json)"));
}

void WriteEntry(const Seq& q, const BuildOptions& o, const fs::path& path, int decoder_threads) {
  const ClipSpec& c = *q.clip;
  media::VideoReaderOptions open_options;
  open_options.threads = decoder_threads;
  media::VideoReader reader(c.path.string(), open_options);
  const media::VideoStreamInfo& vi = reader.info();
  const auto& table = reader.Timestamps();
  if (table.size() < 2)
    throw Error(kComponent, StrCat(c.path.string(), ": has ", table.size(), " video frame(s)"));
  const cv::Rect crop = CropFor(c, vi.width, vi.height, o.frames);
  const int out_w = std::max(2, static_cast<int>(std::lround(crop.width * o.frames.scale)));
  const int out_h = std::max(2, static_cast<int>(std::lround(crop.height * o.frames.scale)));
  media::VideoReaderOptions vo;
  vo.pixel_format = media::PixelFormat::kRgb;  // the layout's order, straight from swscale
  if (crop != cv::Rect(0, 0, vi.width, vi.height)) vo.crop = crop;
  if (out_w != crop.width || out_h != crop.height) {
    vo.width = out_w;
    vo.height = out_h;
  }
  reader.SetOutput(vo);
  media::AudioReaderOptions ao;
  ao.mono = true;
  ao.sample_rate_hz = o.audio_rate_hz;
  media::AudioStreamInfo audio_info;
  const media::AudioBuffer audio = media::ReadAudio(c.path.string(), ao, &audio_info);

  AtomicFile file(path);
  {
    h5::Handle f = h5::CreateFile(file.temp_path());
    const hsize_t t = table.size();
    const int level = o.compression_level;
    h5::Handle video = h5::CreateChunked(
        f.get(), "video", H5T_NATIVE_UINT8, {t, hsize_t(out_h), hsize_t(out_w), 3},
        {1, hsize_t(out_h), hsize_t(out_w), 3}, o.compression_level);
    std::vector<double> pts;
    pts.reserve(table.size());
    media::VideoFrame fr;
    while (reader.Read(&fr)) {
      if (pts.size() >= table.size()) {
        throw Error(kComponent, StrCat(c.path.string(), ": decodes to more frames than its ",
                                       table.size(), " packets"));
      }
      if (!fr.image.isContinuous()) fr.image = fr.image.clone();
      h5::WriteChunk(video.get(), {hsize_t(pts.size()), 0, 0, 0}, fr.image.data,
                     fr.image.total() * 3, level);
      pts.push_back(fr.pts_s);
    }
    media::DecodeDamage damage = reader.damage();
    damage.Add(audio_info.damage);
    CheckDecodeDamage(c.path.string(), damage, o.max_decode_errors);
    if (pts.size() != table.size()) {
      throw Error(kComponent, StrCat(c.path.string(), ": inconsistent: ", pts.size(),
                                     " frames decode but the container lists ", table.size()));
    }
    h5::WriteSmall(f.get(), "video_pts", H5T_NATIVE_DOUBLE, {t}, pts.data());
    const hsize_t n = static_cast<hsize_t>(audio.samples.size());
    const hsize_t achunk = std::max<hsize_t>(1, std::min<hsize_t>(n, 1 << 16));
    h5::Handle ad =
        h5::CreateChunked(f.get(), "audio", H5T_NATIVE_FLOAT, {n}, {achunk}, o.compression_level);
    for (hsize_t off = 0; off < n; off += achunk) {
      const float* from = audio.samples.data() + off;
      std::vector<float> last;  // only the last chunk is short: zero-padded to the chunk size
      if (off + achunk > n) {
        last.assign(achunk, 0.0f);
        std::copy(from, from + (n - off), last.begin());
        from = last.data();
      }
      h5::WriteChunk(ad.get(), {off}, from, achunk * sizeof(float), level);
    }
    int64_t has_masks = 0;
    if (q.truth_clip && q.truth_clip->contains("masks_file")) {
      const fs::path mf = ResolveInside(
          q.session->dir, (*q.truth_clip)["masks_file"].get<std::string>(), "truth masks_file");
      const json masks = LoadMasks(mf);
      const auto& frames = masks["frames"];
      // Each mask belongs to the frame with its PTS, never to a position in a list.
      if (frames.size() != pts.size()) {
        throw Error(kComponent, StrCat(mf.string(), ": ", frames.size(), " mask frames but ",
                                       c.path.string(), " decodes to ", pts.size()));
      }
      for (size_t i = 0; i < frames.size(); ++i) {
        const double mp = frames[i].value("pts_s", std::numeric_limits<double>::quiet_NaN());
        if (!(std::abs(mp - pts[i]) < 0.25 / 1000.0)) {
          throw Error(kComponent,
                      StrCat(mf.string(), ": frames/", i, "/pts_s is ", mp, " s but frame ", i,
                             " of ", c.path.string(), " has PTS ", pts[i], " s"));
        }
      }
      {
        has_masks = 1;
        h5::Handle md = h5::CreateChunked(f.get(), "masks", H5T_NATIVE_UINT8,
                                          {t, hsize_t(out_h), hsize_t(out_w)},
                                          {1, hsize_t(out_h), hsize_t(out_w)}, o.compression_level);
        for (size_t i = 0; i < frames.size(); ++i) {
          cv::Mat m = cv::Mat::zeros(out_h, out_w, CV_8U);
          if (frames[i].contains("rle") && frames[i]["rle"]["size"][0] == vi.height &&
              frames[i]["rle"]["size"][1] == vi.width) {
            const cv::Mat part = DecodeRleCrop(frames[i]["rle"], crop);
            if (part.size() != m.size())
              cv::resize(part, m, m.size(), 0, 0, cv::INTER_NEAREST);
            else
              part.copyTo(m);
          }
          h5::WriteChunk(md.get(), {hsize_t(i), 0, 0, 0}, m.data, m.total(), level);
        }
      }
    }
    h5::SetAttr(f.get(), "frames", static_cast<int64_t>(t));
    h5::SetAttr(f.get(), "width", static_cast<int64_t>(out_w));
    h5::SetAttr(f.get(), "height", static_cast<int64_t>(out_h));
    h5::SetAttr(f.get(), "channel_order", std::string("RGB"));
    h5::SetAttr(f.get(), "source_width", static_cast<int64_t>(vi.width));
    h5::SetAttr(f.get(), "source_height", static_cast<int64_t>(vi.height));
    h5::SetAttr(f.get(), "crop_x", static_cast<int64_t>(crop.x));
    h5::SetAttr(f.get(), "crop_y", static_cast<int64_t>(crop.y));
    h5::SetAttr(f.get(), "crop_width", static_cast<int64_t>(crop.width));
    h5::SetAttr(f.get(), "crop_height", static_cast<int64_t>(crop.height));
    h5::SetAttr(f.get(), "scale", o.frames.scale);
    h5::SetAttr(f.get(), "video_codec", vi.codec);
    h5::SetAttr(f.get(), "video_time_base", vi.time_base.str());
    h5::SetAttr(f.get(), "rotation_deg", static_cast<int64_t>(vi.rotation_deg));
    h5::SetAttr(f.get(), "audio_t0_s", audio.t0_s);
    h5::SetAttr(f.get(), "audio_rate", static_cast<int64_t>(audio.sample_rate_hz));
    h5::SetAttr(f.get(), "audio_samples", static_cast<int64_t>(audio.frames()));
    h5::SetAttr(f.get(), "has_masks", has_masks);
    h5::SetAttr(f.get(), "decode_damaged_frames", damage.damaged_frames);
    if (!damage.first.empty()) h5::SetAttr(f.get(), "decode_damage_first", damage.first);
    h5::FlushFile(f.get(), file.temp_path());
  }
  file.Commit();
}

// Each entry's SHA-256 is recorded beside it (<key>.h5.sha256) once the entry is complete. An
// entry is reused only while its bytes still hash to that: one damaged on disk, half copied or
// edited is decoded again, never copied into a dataset (where avd-eval would fail much later).
fs::path EntryHashPath(const fs::path& entry) { return fs::path(entry.string() + ".sha256"); }

std::string RecordEntryHash(const fs::path& entry) {
  std::string sha = Sha256File(entry);
  WriteFileAtomic(EntryHashPath(entry), sha + "\n");
  return sha;
}

// The recorded hash of a cached entry that is intact; empty when there is none to reuse.
std::string IntactEntry(const fs::path& entry) {
  std::error_code ec;
  if (!fs::exists(entry, ec)) return "";
  std::string recorded;
  if (fs::exists(EntryHashPath(entry), ec)) recorded = ReadFile(EntryHashPath(entry));
  while (!recorded.empty() && std::isspace(static_cast<unsigned char>(recorded.back())))
    recorded.pop_back();
  if (recorded.empty()) {
    LogInfo(kComponent, StrCat(entry.string(),
                               ": cached entry without a recorded hash: decoding the clip again"));
    return "";
  }
  if (Sha256File(entry) != recorded) {
    LogWarning(kComponent,
               StrCat(entry.string(),
                      ": cached entry is damaged (its bytes no longer hash to the SHA-256 recorded "
                      "when it was written): decoding the clip again"));
    return "";
  }
  return recorded;
}

std::string EntryKey(const Seq& q, const std::string& clip_sha, const BuildOptions& o) {
  json k = {{"format", kEntryFormat},
            {"clip_sha256", clip_sha},
            {"frames", FrameOptionsJson(o.frames)},
            {"audio_rate_hz", o.audio_rate_hz},
            {"compression_level", o.compression_level}};
  if (q.clip->anchor_pixel)
    k["anchor_pixel"] = {q.clip->anchor_pixel->x(), q.clip->anchor_pixel->y()};
  if (q.truth_clip && q.truth_clip->contains("masks_file")) {
    k["masks_sha256"] = Sha256File(ResolveInside(
        q.session->dir, (*q.truth_clip)["masks_file"].get<std::string>(), "masks_file"));
  }
  return Sha256Hex(k.dump());
}

// Truth events of a synthetic clip, in the sequence's (cropped, scaled) pixels.
json TruthEvents(const Seq& q, const h5::Handle& entry) {
  json rows = json::array();
  if (!q.truth_clip) return rows;
  const PixelMap map{.crop_x = static_cast<double>(h5::GetAttrInt(entry.get(), "crop_x")),
                     .crop_y = static_cast<double>(h5::GetAttrInt(entry.get(), "crop_y")),
                     .scale = h5::GetAttrDouble(entry.get(), "scale")};
  const cv::Rect frame(0, 0, static_cast<int>(h5::GetAttrInt(entry.get(), "width")),
                       static_cast<int>(h5::GetAttrInt(entry.get(), "height")));
  for (const json& t : (*q.truth_clip)["events"]) {
    EventRecord e = EventFromTruth(t, *q.truth_clip, map);
    e.sequence = q.id;
    e.material = q.clip->material;
    e.object = q.clip->object;
    // Whether the object is in the (cropped) frames at I_e: half its box or more inside. A throw
    // may land outside the crop; such an event can be heard but not seen.
    e.visible = !e.bbox.empty() && 2 * (e.bbox & frame).area() >= e.bbox.area();
    rows.push_back(ToJson(e));
  }
  return rows;
}

// ----------------------------------------------------------------------------------------
// Assembly: the same code joins an unsharded build and merged shards, so both give the same
// bytes.

void SetJsonAttr(hid_t obj, const std::string& key, const json& v) {
  if (v.is_string())
    h5::SetAttr(obj, key, v.get<std::string>());
  else if (v.is_number_integer() || v.is_boolean())
    h5::SetAttr(obj, key, v.get<int64_t>());
  else if (v.is_number())
    h5::SetAttr(obj, key, v.get<double>());
  else if (v.is_null())
    h5::SetAttr(obj, key, kNaN);
  else if (v.is_array())
    h5::SetAttr(obj, key, v.get<std::vector<double>>());
}

struct Assembly {
  json config;
  json sessions = json::array();
  json seqs =
      json::array();  // metas in global order, each {"attrs", "events", "entry", "split", "order"}
  json rejected = json::array();
  std::string plan_key;
};

// Writes the three split files sequence by sequence (in global order, so the bytes do not depend
// on which worker finished first), then the events tables and the card, and swaps the folder in.
class Assembler {
 public:
  Assembler(const fs::path& out_in, const json& config, int64_t total, bool progress_on)
      : out_(fs::absolute(out_in).lexically_normal()),
        config_(config),
        progress_("avd-build: writing", total, progress_on && StderrIsTerminal()) {
    RemoveStaleStages(out_);
    stage_ = StagingPath(out_);
    std::error_code ec;
    fs::remove_all(stage_, ec);
    fs::create_directories(stage_);
    for (Split sp : {Split::kTrain, Split::kVal, Split::kTest}) {
      Part& part = parts_[static_cast<int>(sp)];
      part.name = SplitName(sp);
      part.file = h5::CreateFile(stage_ / (part.name + ".h5"));
      h5::SetAttr(part.file.get(), "format", std::string("avd-dataset"));
      h5::SetAttr(part.file.get(), "version", static_cast<int64_t>(1));
      h5::SetAttr(part.file.get(), "split", part.name);
      h5::SetAttr(part.file.get(), "generator", StrCat("avd-build ", VersionString()));
      part.group = h5::CreateGroup(part.file.get(), "sequences");
    }
  }

  ~Assembler() {
    if (!finished_) {
      for (Part& p : parts_) {
        p.group.Reset();
        p.file.Reset();
      }
      std::error_code ec;
      fs::remove_all(stage_, ec);
    }
  }

  void Add(const json& meta, const fs::path& entry) {
    const std::string split = meta["split"];
    Part* part = nullptr;
    for (Part& p : parts_) {
      if (p.name == split) part = &p;
    }
    const std::string id = meta["attrs"]["id"];
    {
      // HDF5 1.10 crashes inside H5Ocopy when the disk fills during the copy: look first. The
      // copy takes about the entry's size (its chunks are copied as they are compressed).
      std::error_code ec;
      const uintmax_t need = fs::file_size(entry, ec) + (uintmax_t{16} << 20);
      const fs::space_info room = fs::space(stage_, ec);
      if (!ec && room.available < need) {
        throw Error(kComponent, StrCat(out_.string(), ": no room on its disk for ", id, " (",
                                       need >> 20, " MiB needed, ", room.available >> 20,
                                       " MiB free); nothing was replaced"));
      }
      h5::Handle src = h5::OpenFile(entry);
      h5::Copy(src.get(), ".", part->group.get(), id);
    }
    h5::Handle g = h5::OpenGroup(part->group.get(), id);
    for (const auto& [k, v] : meta["attrs"].items()) SetJsonAttr(g.get(), k, v);
    for (const json& e : meta["events"]) part->rows.push_back(ToRow(EventFromJson(e)));
    if (meta.contains("zed_missing")) {
      zed_missing_.push_back(meta["zed_missing"]);
      LogWarning(
          "avd-build",
          StrCat(id, ": no ZED baseline: ", meta["zed_missing"]["reason"].get<std::string>()));
    }
    const std::string mat = meta["attrs"]["material"];
    const std::string bin = meta["attrs"].value("distance_bin", "unknown");
    json& cell = part->counts[mat][bin];
    cell = cell.is_null() ? 1 : cell.get<int>() + 1;
    ++part->sequences;
    index_.push_back({{"id", id},
                      {"split", split},
                      {"session", meta["attrs"]["session"]},
                      {"clip", meta["attrs"]["clip"]},
                      {"material", mat},
                      {"object", meta["attrs"]["object"]},
                      {"range_m", meta["attrs"].value("range_m", json(nullptr))},
                      {"distance_bin", bin},
                      {"events", meta["events"].size()}});
    progress_.Advance();
  }

  BuildReport Finish(const json& sessions, const json& sources, const json& rejected) {
    progress_.Finish();
    BuildReport rep;
    const h5::Handle etype = EventRowType();
    json counts = json::object(), split_info = json::object();
    for (Part& p : parts_) {
      h5::WriteSmall(p.file.get(), "events", etype.get(), {p.rows.size()}, p.rows.data());
      h5::FlushFile(p.file.get(), stage_ / (p.name + ".h5"));
      counts[p.name] = p.counts;
      split_info[p.name] = {
          {"file", p.name + ".h5"}, {"sequences", p.sequences}, {"events", p.rows.size()}};
      rep.events += static_cast<int>(p.rows.size());
      rep.sequences += p.sequences;
      p.group.Reset();
      p.file.Reset();
    }
    rep.train = parts_[0].sequences;
    rep.val = parts_[1].sequences;
    rep.test = parts_[2].sequences;
    const json card = {
        {"format", "avd-dataset"},
        {"version", 1},
        {"tool", {{"name", "avd-build"}, {"version", VersionString()}}},
        {"config", config_},
        {"bins_m", config_["bins_m"]},
        {"bin_names", RangeBins(config_["bins_m"].get<std::vector<double>>()).names()},
        {"sessions", sessions},
        {"splits", split_info},
        {"counts", counts},
        {"sequences", index_},
        {"sources", sources},
        {"rejected", rejected},
        {"zed_missing", zed_missing_}};
    avd::json::Validate(card, avd::json::Schema("dataset"), "dataset.json (generated)");
    WriteFileAtomic(stage_ / "dataset.json", card.dump(2) + "\n");
    SwapDirectoryInto(stage_, out_);
    finished_ = true;
    rep.out = out_;
    for (const json& r : rejected)
      rep.rejected.push_back({r["session"], r["clip"], r["path"], r["reason"]});
    for (const json& z : zed_missing_)
      rep.zed_missing.push_back({z["sequence"], z["path"], z["reason"]});
    return rep;
  }

 private:
  struct Part {
    std::string name;
    h5::Handle file, group;
    std::vector<EventRow> rows;
    json counts = json::object();
    int sequences = 0;
  };
  fs::path out_, stage_;
  json config_;
  Part parts_[3];
  json index_ = json::array();
  json zed_missing_ = json::array();
  Progress progress_;
  bool finished_ = false;
};

}  // namespace

// ------------------------------------------------------------------------------------------

void BuildOptions::Check() const {
  CheckOption(!sessions.empty(), kComponent, "at least one --session is needed");
  CheckOption(!out.empty(), kComponent, "--out is required");
  split.Check();
  CheckOption(RangeBins::Valid(bins_m), kComponent,
              "bins_m must be finite, ascending edges in metres");
  CheckOption(frames.crop_width >= 0 && frames.crop_height >= 0 && frames.crop_width % 2 == 0 &&
                  frames.crop_height % 2 == 0,
              kComponent, "frames.crop must be even and >= 0");
  CheckOption(frames.anchor_y_frac >= 0 && frames.anchor_y_frac <= 1, kComponent,
              "frames.anchor_y_frac must lie in [0, 1]");
  CheckOption(frames.scale > 0 && frames.scale <= 1, kComponent, "frames.scale must lie in (0, 1]");
  CheckOption(audio_rate_hz >= 8000 && audio_rate_hz <= 192000, kComponent,
              "audio.sample_rate_hz must lie in [8000, 192000]");
  CheckOption(compression_level >= 0 && compression_level <= 12, kComponent,
              "compression.level must lie in [0, 12]");
  marker.Check();
  CheckOption(zed_window_px >= 0 && zed_window_px <= 50, kComponent,
              "zed.window_px must lie in [0, 50]");
  CheckOption(jobs >= 0, kComponent, "jobs must be >= 0");
  CheckOption(max_decode_errors >= 0, kComponent, "decode.max_errors must be >= 0");
  CheckOption(shard_count == 0 || (shard_index >= 1 && shard_index <= shard_count), kComponent,
              "--shard K/N needs 1 <= K <= N");
}

void ApplyBuildConfig(const json& cfg, BuildOptions* o) {
  avd::json::Validate(cfg, avd::json::Schema("build-config"), "build config", ErrorKind::kUsage);
  if (cfg.contains("seed")) o->split.seed = cfg["seed"];
  if (cfg.contains("split")) {
    const json& s = cfg["split"];
    if (s.contains("train")) o->split.train = s["train"];
    if (s.contains("val")) o->split.val = s["val"];
    if (s.contains("test")) o->split.test = s["test"];
    if (s.contains("by")) o->split.by = ParseSplitBy(s["by"]);
  }
  if (cfg.contains("bins_m")) o->bins_m = cfg["bins_m"].get<std::vector<double>>();
  if (cfg.contains("frames")) {
    const json& f = cfg["frames"];
    if (f.contains("crop")) {
      o->frames.crop_width = f["crop"][0];
      o->frames.crop_height = f["crop"][1];
    }
    if (f.contains("anchor_y_frac")) o->frames.anchor_y_frac = f["anchor_y_frac"];
    if (f.contains("scale")) o->frames.scale = f["scale"];
  }
  if (cfg.contains("audio") && cfg["audio"].contains("sample_rate_hz"))
    o->audio_rate_hz = cfg["audio"]["sample_rate_hz"];
  if (cfg.contains("compression") && cfg["compression"].contains("level"))
    o->compression_level = cfg["compression"]["level"];
  if (cfg.contains("lidar")) {
    const json& l = cfg["lidar"];
    if (l.contains("search_radius_m")) o->marker.search_radius_m = l["search_radius_m"];
    if (l.contains("min_reflectivity")) o->marker.min_reflectivity = l["min_reflectivity"];
    if (l.contains("cluster_tolerance_m")) o->marker.cluster_tolerance_m = l["cluster_tolerance_m"];
    if (l.contains("cluster_tolerance_per_m"))
      o->marker.cluster_tolerance_per_m = l["cluster_tolerance_per_m"];
    if (l.contains("min_points")) o->marker.min_points = l["min_points"];
  }
  if (cfg.contains("zed") && cfg["zed"].contains("window_px"))
    o->zed_window_px = cfg["zed"]["window_px"];
  if (cfg.contains("decode") && cfg["decode"].contains("max_errors"))
    o->max_decode_errors = cfg["decode"]["max_errors"];
}

json BuildConfigJson(const BuildOptions& o) {
  return {{"seed", o.split.seed},
          {"split",
           {{"train", o.split.train},
            {"val", o.split.val},
            {"test", o.split.test},
            {"by", SplitByName(o.split.by)}}},
          {"bins_m", o.bins_m},
          {"frames", FrameOptionsJson(o.frames)},
          {"audio", {{"sample_rate_hz", o.audio_rate_hz}}},
          {"compression", {{"level", o.compression_level}}},
          {"lidar",
           {{"search_radius_m", o.marker.search_radius_m},
            {"min_reflectivity", o.marker.min_reflectivity},
            {"cluster_tolerance_m", o.marker.cluster_tolerance_m},
            {"cluster_tolerance_per_m", o.marker.cluster_tolerance_per_m},
            {"min_points", o.marker.min_points}}},
          {"zed", {{"window_px", o.zed_window_px}}},
          {"decode", {{"max_errors", o.max_decode_errors}}}};
}

json BuildReport::ToJson() const {
  json rej = json::array();
  for (const Rejected& r : rejected)
    rej.push_back(
        {{"session", r.session}, {"clip", r.clip}, {"path", r.path}, {"reason", r.reason}});
  return {{"out", out.string()}, {"shard", shard},    {"sequences", sequences}, {"train", train},
          {"val", val},          {"test", test},      {"events", events},       {"reused", reused},
          {"rejected", rej},     {"seconds", seconds}};
}

namespace {
// The decoded entry of one clip and what the dataset records of it, or why it is rejected.
json ProcessClip(Seq& q, const fs::path& cache, const BuildOptions& o, int decoder_threads,
                 fs::path* entry_out, bool* reused) {
  std::error_code ec;
  if (!q.geometry_error.empty()) throw Error(kComponent, q.geometry_error);
  if (!fs::exists(q.clip->path, ec))
    throw Error(kComponent, StrCat(q.clip->path.string(), ": no such file"));
  ZedBaseline(*q.session, *q.clip, o, &q);
  const std::string sha = Sha256File(q.clip->path);
  json sources = json::array({{{"path", q.session->name + "/" + q.clip->path_rel},
                               {"sha256", sha},
                               {"bytes", fs::file_size(q.clip->path)}}});
  if (q.clip->zed_depth && fs::is_regular_file(*q.clip->zed_depth, ec)) {
    sources.push_back({{"path", q.session->name + "/" + q.clip->zed_depth_rel},
                       {"sha256", Sha256File(*q.clip->zed_depth)},
                       {"bytes", fs::file_size(*q.clip->zed_depth)}});
  }
  const fs::path entry = cache / (EntryKey(q, sha, o) + ".h5");
  std::string entry_sha = o.use_cache ? IntactEntry(entry) : "";
  *reused = !entry_sha.empty();
  if (!*reused) {
    WriteEntry(q, o, entry, decoder_threads);
    entry_sha = RecordEntryHash(entry);
  }
  h5::Handle f = h5::OpenFile(entry);
  // A reused entry passed the damage check of the build that wrote it, perhaps with a looser limit.
  if (h5::HasAttr(f.get(), "decode_damaged_frames")) {
    media::DecodeDamage d;
    d.damaged_frames = h5::GetAttrInt(f.get(), "decode_damaged_frames");
    if (h5::HasAttr(f.get(), "decode_damage_first"))
      d.first = h5::GetAttrString(f.get(), "decode_damage_first");
    CheckDecodeDamage(q.clip->path.string(), d, o.max_decode_errors);
  }
  json m = {{"attrs", q.attrs},          {"split", SplitName(q.split)},
            {"order", q.order},          {"entry", entry.filename().string()},
            {"entry_sha256", entry_sha}, {"sources", sources}};
  m["attrs"]["source_sha256"] = sha;
  m["attrs"]["truth"] = q.truth_clip ? 1 : 0;
  m["events"] = TruthEvents(q, f);
  if (!q.zed_missing.empty()) {
    m["zed_missing"] = {{"sequence", q.id},
                        {"path", q.session->name + "/" + q.clip->zed_depth_rel},
                        {"reason", q.zed_missing}};
  }
  *entry_out = entry;
  return m;
}

// The files every session contributes (manifest, truth, lidar scans), keyed by their dataset path.
void SessionSources(const Plan& plan, std::map<std::string, json>* sources) {
  std::error_code ec;
  for (const Session& s : plan.sessions) {
    // The manifest and the truth were hashed as they were read (LoadSession): not read again.
    auto add = [&](const fs::path& p, const std::string& known_sha256) {
      const std::string rel = s.name + "/" + p.lexically_relative(s.dir).string();
      if (!sources->count(rel)) {
        (*sources)[rel] = {{"path", rel},
                           {"sha256", known_sha256.empty() ? Sha256File(p) : known_sha256},
                           {"bytes", fs::file_size(p)}};
      }
    };
    add(s.dir / "session.json", s.manifest_sha256);
    if (s.truth_path) add(*s.truth_path, s.truth_sha256);
    for (const AnchorSpec& an : s.anchors) {
      if (an.lidar && fs::is_regular_file(*an.lidar, ec)) add(*an.lidar, "");
    }
  }
}

json SourceList(const std::map<std::string, json>& sources) {
  json out = json::array();
  for (const auto& [path, src] : sources) out.push_back(src);
  return out;
}

json RejectedRow(const json& attrs, size_t order, const std::string& reason) {
  return {{"session", attrs["session"]},
          {"clip", attrs["clip"]},
          {"path", attrs["source"]},
          {"reason", reason},
          {"order", order}};
}

// The same recording must not be used twice (a --session given twice under two names, or two
// sessions sharing a clip): it could land in train and in test. The first in the global order is
// kept and later copies are rejected, by the unsharded build and by the merge alike.
class DuplicateFilter {
 public:
  // Empty when `meta`'s clip is new, else why it is rejected.
  std::string Check(const json& meta) {
    const std::string sha = meta["attrs"]["source_sha256"];
    const auto [it, fresh] = first_.emplace(sha, meta["attrs"]["id"].get<std::string>());
    if (fresh) return "";
    return StrCat("the same recording as ", it->second, " (SHA-256 ", sha.substr(0, 16),
                  "...): a clip is used once, or it could be in two splits");
  }

 private:
  std::map<std::string, std::string> first_;
};

// A dataset with no sequence is no result: it must not replace a previous one.
void CheckSomeAccepted(size_t accepted, const json& rejected) {
  if (accepted > 0) return;
  std::string first = rejected.empty() ? std::string("there were no clips")
                                       : rejected[0]["reason"].get<std::string>();
  throw Error(kComponent,
              StrCat("no sequence was accepted (", rejected.size(),
                     " clip(s) rejected; first: ", first, "): nothing was written or replaced"));
}
}  // namespace

const OutputKind& DatasetOutputKind() {
  static const OutputKind k{"avd-build", "dataset", "dataset.json", "avd-dataset", "/tool/name"};
  return k;
}

const OutputKind& ShardOutputKind() {
  static const OutputKind k{"avd-build", "shard", "shard.json", "avd-build-shard", ""};
  return k;
}

BuildReport Build(const BuildOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  o.Check();
  const bool sharded = o.shard_count > 0;
  std::vector<fs::path> inputs = o.sessions;
  inputs.insert(inputs.end(), o.also_read.begin(), o.also_read.end());
  // Before any work: the output is normalised, never over an input, locked, and only ever a
  // previous output of this tool.
  const OutputTarget target(o.out, sharded ? ShardOutputKind() : DatasetOutputKind(), inputs);
  const fs::path& out = target.path();
  fs::path cache = sharded ? out / "entries" : fs::path(out.string() + ".cache");
  if (!sharded && !o.cache_dir.empty()) {
    cache = NormalizeOutputPath(o.cache_dir, "--cache");
    inputs.push_back(out);
    CheckNoOverlap(cache, inputs, "--cache");
  }
  Plan plan = MakePlan(o);
  fs::create_directories(cache);
  RemoveStaleTemps(cache);  // entries half-written by killed runs

  // This run's sequences: all, or every N-th of a shard.
  std::vector<Seq*> todo;
  for (Seq& q : plan.seqs) {
    if (!sharded ||
        static_cast<int>(q.order % static_cast<size_t>(o.shard_count)) == o.shard_index - 1)
      todo.push_back(&q);
  }
  Assembly a;
  a.config = BuildConfigJson(o);
  a.plan_key = plan.key;
  for (const Session& s : plan.sessions) {
    a.sessions.push_back(
        {{"name", s.name}, {"manifest_sha256", s.manifest_sha256}, {"clips", s.clips.size()}});
  }
  std::map<std::string, json> sources;
  SessionSources(plan, &sources);

  // Clips decode on the pool; this thread copies finished sequences into the split files in the
  // global order (ParallelOrdered), so the bytes do not depend on timing.
  const ParallelOptions pool{.jobs = o.jobs};
  const int decoder_threads =
      std::max(1, static_cast<int>(std::max(1u, std::thread::hardware_concurrency())) /
                      pool.Workers(todo.size()));
  struct ClipDone {
    json meta;
    fs::path entry;
    bool reused = false;
  };
  Progress progress(sharded ? "avd-build: shard clips" : "avd-build: clips",
                    static_cast<int64_t>(todo.size()), o.progress && StderrIsTerminal());
  std::unique_ptr<Assembler> assembler;
  if (!sharded) {
    assembler =
        std::make_unique<Assembler>(out, a.config, static_cast<int64_t>(todo.size()), false);
  }
  DuplicateFilter duplicates;
  int n_reused = 0;
  std::exception_ptr strict_failure;
  ParallelOrdered<ClipDone>(
      todo.size(), pool,
      [&](size_t i) {
        Seq& q = *todo[i];
        ClipDone d;
        try {
          d.meta = ProcessClip(q, cache, o, decoder_threads, &d.entry, &d.reused);
        } catch (const Error&) {
          throw;
        } catch (const std::exception& e) {
          // Not only our own errors: whatever one clip does (a filesystem error, no memory for
          // its frames) rejects that clip, not the batch.
          throw Error(kComponent, StrCat(q.clip->path.string(), ": ", e.what()));
        }
        return d;
      },
      [&](size_t i, Outcome<ClipDone>& r) {
        progress.Advance();
        const Seq& q = *todo[i];
        std::string reason = r.message();
        if (!reason.empty() && o.strict) {
          strict_failure = std::make_exception_ptr(
              Error(kComponent, StrCat("--strict: ", q.id, " rejected: ", reason)));
          return false;
        }
        // Duplicates are found by the merge of shards, over all of them.
        if (reason.empty() && !sharded) reason = duplicates.Check(r.value().meta);
        if (!reason.empty()) {
          a.rejected.push_back(RejectedRow(q.attrs, q.order, reason));
          LogWarning("avd-build", StrCat("rejected ", q.id, ": ", reason));
          return true;
        }
        ClipDone& d = r.value();
        n_reused += d.reused ? 1 : 0;
        if (assembler) {
          for (const json& src : d.meta["sources"]) sources[src["path"].get<std::string>()] = src;
          assembler->Add(d.meta, d.entry);
        }
        a.seqs.push_back(std::move(d.meta));
        return true;
      });
  progress.Finish();
  if (strict_failure) std::rethrow_exception(strict_failure);

  BuildReport rep;
  if (sharded) {
    // The merge reads each sequence's own sources, entry hash and ZED notes from its meta.
    const json shard = {{"format", "avd-build-shard"},
                        {"version", 2},
                        {"plan_key", a.plan_key},
                        {"shard", {o.shard_index, o.shard_count}},
                        {"config", a.config},
                        {"sessions", a.sessions},
                        {"sources", SourceList(sources)},
                        {"sequences", a.seqs},
                        {"rejected", a.rejected}};
    WriteFileAtomic(out / "shard.json", shard.dump(2) + "\n");
    rep.out = out;
    rep.shard = true;
    rep.sequences = static_cast<int>(a.seqs.size());
    for (const json& r : a.rejected)
      rep.rejected.push_back({r["session"], r["clip"], r["path"], r["reason"]});
  } else {
    CheckSomeAccepted(a.seqs.size(), a.rejected);
    for (json& r : a.rejected) r.erase("order");
    rep = assembler->Finish(a.sessions, SourceList(sources), a.rejected);
  }
  rep.reused = n_reused;
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return rep;
}

namespace {
// An entry of a shard whose bytes no longer hash to what its shard.json recorded: the merge
// stops (nothing is replaced) and says which shard to run again; that run decodes it anew.
void CheckShardEntry(const fs::path& entry, const json& meta, const json& shard) {
  const std::string want = meta.value("entry_sha256", std::string());
  if (!want.empty() && Sha256File(entry) == want) return;
  throw Error(
      kComponent,
      StrCat(
          entry.string(), ": damaged shard entry (",
          want.empty() ? "no recorded hash" : "its SHA-256 differs from shard.json's",
          "); run shard ", shard["shard"][0].get<int>(), "/", shard["shard"][1].get<int>(),
          " again (avd-build ... --shard K/N --out the same folder): it decodes that clip anew"));
}
}  // namespace

BuildReport MergeShards(const std::vector<fs::path>& shards, const fs::path& out_in,
                        bool progress) {
  const auto t0 = std::chrono::steady_clock::now();
  if (shards.empty()) throw Error(kComponent, "merge: no shard folders given", ErrorKind::kUsage);
  const OutputTarget target(out_in, DatasetOutputKind(), shards);
  Assembly a;
  std::set<int> seen;
  int count = 0;
  std::vector<std::pair<json, const json*>> seqs;  // meta, its shard.json
  std::vector<json> docs;
  docs.reserve(shards.size());
  json rejected = json::array();
  std::map<std::string, json> sources;
  std::map<std::string, fs::path> shard_dirs;
  for (const fs::path& dir : shards) {
    const fs::path sj = dir / "shard.json";
    std::error_code ec;
    if (!fs::exists(sj, ec))
      throw Error(kComponent, StrCat(dir.string(), ": not a shard folder (no shard.json)"));
    docs.push_back(avd::json::ParseFile(sj));
    const json& s = docs.back();
    if (s.value("format", "") != "avd-build-shard" || s.value("version", 0) != 2) {
      throw Error(kComponent, StrCat(sj.string(),
                                     ": not a shard of this avd-build (format avd-build-shard "
                                     "version 2); build it again"));
    }
    const int k = s["shard"][0], n = s["shard"][1];
    if (a.plan_key.empty()) {
      a.plan_key = s["plan_key"];
      a.config = s["config"];
      a.sessions = s["sessions"];
      count = n;
    } else if (s["plan_key"] != a.plan_key || n != count) {
      throw Error(kComponent,
                  StrCat(sj.string(),
                         ": belongs to a different build (other sessions, config or shard count)"));
    }
    if (!seen.insert(k).second)
      throw Error(kComponent, StrCat(sj.string(), ": shard ", k, "/", n, " is given twice"));
    for (const json& r : s["rejected"]) rejected.push_back(r);
    for (const json& src : s["sources"]) sources[src["path"].get<std::string>()] = src;
    shard_dirs[s["shard"].dump()] = dir;
  }
  if (static_cast<int>(seen.size()) != count) {
    std::string missing;
    for (int k = 1; k <= count; ++k) {
      if (!seen.count(k)) missing += StrCat(missing.empty() ? "" : ", ", k, "/", count);
    }
    throw Error(kComponent, StrCat("merge: missing shard(s) ", missing));
  }
  for (const json& s : docs) {
    for (const json& m : s["sequences"]) seqs.emplace_back(m, &s);
  }
  auto by_order = [](const json& x, const json& y) {
    return x["order"].get<size_t>() < y["order"].get<size_t>();
  };
  std::sort(seqs.begin(), seqs.end(),
            [&](const auto& x, const auto& y) { return by_order(x.first, y.first); });
  // The same rule as the unsharded build, over every shard: later copies of a recording go.
  DuplicateFilter duplicates;
  std::vector<std::pair<json, const json*>> kept;
  for (auto& [m, shard] : seqs) {
    const std::string why = duplicates.Check(m);
    if (why.empty()) {
      kept.emplace_back(std::move(m), shard);
    } else {
      rejected.push_back(RejectedRow(m["attrs"], m["order"].get<size_t>(), why));
    }
  }
  std::sort(rejected.begin(), rejected.end(), by_order);
  CheckSomeAccepted(kept.size(), rejected);
  for (json& r : rejected) r.erase("order");
  for (const auto& [m, shard] : kept) {
    for (const json& src : m["sources"]) sources[src["path"].get<std::string>()] = src;
  }
  Assembler assembler(target.path(), a.config, static_cast<int64_t>(kept.size()), progress);
  for (const auto& [m, shard] : kept) {
    const fs::path entry =
        shard_dirs.at((*shard)["shard"].dump()) / "entries" / m["entry"].get<std::string>();
    CheckShardEntry(entry, m, *shard);
    assembler.Add(m, entry);
  }
  BuildReport rep = assembler.Finish(a.sessions, SourceList(sources), rejected);
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return rep;
}

}  // namespace avd::dataset
