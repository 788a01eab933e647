// A clip's entry (docs/dataset.md, "cache"): its frames cropped and scaled, PTS, audio and masks
// decoded once into an HDF5 file keyed by the clip's content and the options, hashed beside it
// so a damaged entry is rebuilt rather than reused.
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <opencv2/imgproc.hpp>
#include <set>

#include "libavd/core/error.h"
#include "libavd/core/hash.h"
#include "libavd/core/json.h"
#include "libavd/core/log.h"
#include "libavd/core/paths.h"
#include "libavd/core/rle.h"
#include "libavd/core/stats.h"
#include "libavd/dataset/build_internal.h"
#include "libavd/dataset/event_record.h"
#include "libavd/dataset/h5.h"
#include "libavd/media/audio_reader.h"
#include "libavd/media/video_reader.h"

namespace fs = std::filesystem;

namespace avd::dataset::build_detail {
namespace {
constexpr int kEntryFormat =
    2;  // bump when the cached entry layout or its pixels change (2: RGB from swscale)
}  // namespace

namespace {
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
}  // namespace

namespace {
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

namespace {
// Where the entry's frames come from in the source and their size in the entry.
struct EntryGeometry {
  cv::Rect crop;
  int out_w = 0, out_h = 0;
};

// The crop and scale of build.json's frames section, set on the reader (RGB, the layout's order,
// straight from swscale).
EntryGeometry SetFrameOutput(const ClipSpec& c, const BuildOptions& o, media::VideoReader* reader) {
  const media::VideoStreamInfo& vi = reader->info();
  EntryGeometry g;
  g.crop = CropFor(c, vi.width, vi.height, o.frames);
  g.out_w = std::max(2, static_cast<int>(std::lround(g.crop.width * o.frames.scale)));
  g.out_h = std::max(2, static_cast<int>(std::lround(g.crop.height * o.frames.scale)));
  media::VideoReaderOptions vo;
  vo.pixel_format = media::PixelFormat::kRgb;
  if (g.crop != cv::Rect(0, 0, vi.width, vi.height)) vo.crop = g.crop;
  if (g.out_w != g.crop.width || g.out_h != g.crop.height) {
    vo.width = g.out_w;
    vo.height = g.out_h;
  }
  reader->SetOutput(vo);
  return g;
}

// /video, a chunk per frame; returns each frame's PTS (from the container). `window`: a take's
// `listed` frames from where the reader stands, not the whole clip. `keep`: the frames too, for
// the labeller.
std::vector<double> WriteVideo(hid_t f, media::VideoReader* reader, const EntryGeometry& g,
                               size_t listed, bool window, int level, const std::string& clip,
                               std::vector<cv::Mat>* keep) {
  h5::Handle video = h5::CreateChunked(f, "video", H5T_NATIVE_UINT8,
                                       {listed, hsize_t(g.out_h), hsize_t(g.out_w), 3},
                                       {1, hsize_t(g.out_h), hsize_t(g.out_w), 3}, level);
  std::vector<double> pts;
  pts.reserve(listed);
  media::VideoFrame fr;
  while ((!window || pts.size() < listed) && reader->Read(&fr)) {
    if (pts.size() >= listed) {
      throw Error(kComponent,
                  StrCat(clip, ": decodes to more frames than its ", listed, " packets"));
    }
    if (!fr.image.isContinuous()) fr.image = fr.image.clone();
    h5::WriteChunk(video.get(), {hsize_t(pts.size()), 0, 0, 0}, fr.image.data, fr.image.total() * 3,
                   level);
    pts.push_back(fr.pts_s);
    if (keep) keep->push_back(fr.image.clone());
  }
  return pts;
}

// /audio in 64K-sample chunks; only the last is short, zero-padded to the chunk size.
void WriteAudio(hid_t f, const media::AudioBuffer& audio, int level) {
  h5::WriteFloats(f, "audio", audio.samples, level);
}

// The truth's masks file of the sequence (a take's own: a long recording's are per take), or none.
std::optional<fs::path> TruthMasks(const Seq& q) {
  const json* holder = q.take ? q.truth_take : q.truth_clip;
  if (!holder || !holder->contains("masks_file")) return std::nullopt;
  return ResolveInside(q.session->dir, (*holder)["masks_file"].get<std::string>(),
                       "truth masks_file");
}

// /masks from the truth's masks file, cropped and scaled as the frames; each mask belongs to the
// frame with its PTS, never to a position in a list. False when the clip has no masks.
bool WriteMasks(hid_t f, const Seq& q, const std::vector<double>& pts,
                const media::VideoStreamInfo& vi, const EntryGeometry& g, int level) {
  const std::optional<fs::path> masks_file = TruthMasks(q);
  if (!masks_file) return false;
  const std::string clip = q.clip->path.string();
  const fs::path& mf = *masks_file;
  const json masks = LoadMasks(mf);
  const auto& frames = masks["frames"];
  if (frames.size() != pts.size()) {
    throw Error(kComponent, StrCat(mf.string(), ": ", frames.size(), " mask frames but ", clip,
                                   " decodes to ", pts.size()));
  }
  for (size_t i = 0; i < frames.size(); ++i) {
    const double mp = frames[i].value("pts_s", std::numeric_limits<double>::quiet_NaN());
    if (!(std::abs(mp - pts[i]) < 0.25 / 1000.0)) {
      throw Error(kComponent, StrCat(mf.string(), ": frames/", i, "/pts_s is ", mp, " s but frame ",
                                     i, " of ", clip, " has PTS ", pts[i], " s"));
    }
  }
  const hsize_t t = pts.size();
  h5::Handle md =
      h5::CreateChunked(f, "masks", H5T_NATIVE_UINT8, {t, hsize_t(g.out_h), hsize_t(g.out_w)},
                        {1, hsize_t(g.out_h), hsize_t(g.out_w)}, level);
  for (size_t i = 0; i < frames.size(); ++i) {
    cv::Mat m = cv::Mat::zeros(g.out_h, g.out_w, CV_8U);
    if (frames[i].contains("rle") && frames[i]["rle"]["size"][0] == vi.height &&
        frames[i]["rle"]["size"][1] == vi.width) {
      const cv::Mat part = DecodeRleCrop(frames[i]["rle"], g.crop);
      if (part.size() != m.size())
        cv::resize(part, m, m.size(), 0, 0, cv::INTER_NEAREST);
      else
        part.copyTo(m);
    }
    h5::WriteChunk(md.get(), {hsize_t(i), 0, 0, 0}, m.data, m.total(), level);
  }
  return true;
}

// Whether the clip's masks and events come from the labeller: its truth has no masks.
bool FromLabeller(const Seq& q, const BuildOptions& o) {
  return o.segment && o.labeller && !TruthMasks(q);
}

// /masks and the `label_events` attribute from the labeller (docs/dataset.md, "Masks of real
// recordings"); false when it found no collision (the clip then has neither).
bool WriteLabels(hid_t f, const Seq& q, const BuildOptions& o, const std::vector<cv::Mat>& frames,
                 const std::vector<double>& pts, const media::AudioBuffer& audio) {
  const LabelInput in{.frames = frames,
                      .pts_s = pts,
                      .audio = audio.samples,
                      .audio_rate = audio.sample_rate_hz,
                      .audio_t0_s = audio.t0_s,
                      .temperature_c = q.attrs.value("temperature_c", 20.0),
                      .range_m = q.attrs.contains("range_m") && q.attrs["range_m"].is_number()
                                     ? q.attrs["range_m"].get<double>()
                                     : std::numeric_limits<double>::quiet_NaN(),
                      .device = DeviceOf(q.attrs),
                      .material = q.clip->material};
  const ObjectLabels labels = o.labeller.label(in);
  h5::SetAttr(f, "mask_source", labels.events.empty() ? std::string("none") : o.labeller.name);
  h5::SetAttr(f, "label_dropped_events", static_cast<int64_t>(labels.dropped_events));
  json events = json::array();
  for (const EventRecord& e : labels.events) events.push_back(ToJson(e));
  h5::SetAttr(f, "label_events", events.dump());
  if (labels.events.empty()) return false;
  if (labels.masks.size() != frames.size()) {
    throw Error(kComponent, StrCat(q.clip->path.string(), ": the labeller gave ",
                                   labels.masks.size(), " masks for ", frames.size(), " frames"));
  }
  const hsize_t t = frames.size(), h = hsize_t(frames[0].rows), w = hsize_t(frames[0].cols);
  h5::Handle md =
      h5::CreateChunked(f, "masks", H5T_NATIVE_UINT8, {t, h, w}, {1, h, w}, o.compression_level);
  const cv::Mat none = cv::Mat::zeros(frames[0].size(), CV_8U);
  for (size_t i = 0; i < frames.size(); ++i) {
    const cv::Mat& m = labels.masks[i].empty() ? none : labels.masks[i];
    if (m.size() != none.size() || m.type() != CV_8U || !m.isContinuous())
      throw Error(kComponent, StrCat(q.clip->path.string(), ": the labeller's mask of frame ", i,
                                     " is not a ", none.cols, "x", none.rows, " 8-bit image"));
    h5::WriteChunk(md.get(), {hsize_t(i), 0, 0}, m.data, m.total(), o.compression_level);
  }
  return true;
}

// The entry's attributes (docs/dataset.md, "entry").
void WriteEntryAttrs(hid_t f, size_t frames, const EntryGeometry& g, const BuildOptions& o,
                     const media::VideoStreamInfo& vi, const media::AudioBuffer& audio,
                     bool has_masks, const media::DecodeDamage& damage) {
  h5::SetAttr(f, "frames", static_cast<int64_t>(frames));
  h5::SetAttr(f, "width", static_cast<int64_t>(g.out_w));
  h5::SetAttr(f, "height", static_cast<int64_t>(g.out_h));
  h5::SetAttr(f, "channel_order", std::string("RGB"));
  h5::SetAttr(f, "source_width", static_cast<int64_t>(vi.width));
  h5::SetAttr(f, "source_height", static_cast<int64_t>(vi.height));
  h5::SetAttr(f, "crop_x", static_cast<int64_t>(g.crop.x));
  h5::SetAttr(f, "crop_y", static_cast<int64_t>(g.crop.y));
  h5::SetAttr(f, "crop_width", static_cast<int64_t>(g.crop.width));
  h5::SetAttr(f, "crop_height", static_cast<int64_t>(g.crop.height));
  h5::SetAttr(f, "scale", o.frames.scale);
  h5::SetAttr(f, "video_codec", vi.codec);
  h5::SetAttr(f, "video_time_base", vi.time_base.str());
  h5::SetAttr(f, "rotation_deg", static_cast<int64_t>(vi.rotation_deg));
  h5::SetAttr(f, "audio_t0_s", audio.t0_s);
  h5::SetAttr(f, "audio_rate", static_cast<int64_t>(audio.sample_rate_hz));
  h5::SetAttr(f, "audio_samples", static_cast<int64_t>(audio.frames()));
  h5::SetAttr(f, "has_masks", int64_t{has_masks ? 1 : 0});
  h5::SetAttr(f, "decode_damaged_frames", damage.damaged_frames);
  if (!damage.first.empty()) h5::SetAttr(f, "decode_damage_first", damage.first);
}
}  // namespace

// The sequence's frames in the clip's timestamp table: all, or a take's window (its first and
// last frame's PTS, each to within a quarter of a millisecond).
struct FrameSpan {
  size_t first = 0, count = 0;
};
FrameSpan SeqFrames(const Seq& q, const std::vector<media::FrameTimestamp>& table) {
  if (!q.take) return {0, table.size()};
  constexpr double kTolS = 0.25e-3;
  const auto at_or_after = [](const media::FrameTimestamp& f, double t) { return f.pts_s < t; };
  const auto lo =
      std::lower_bound(table.begin(), table.end(), q.take->t_from_s - kTolS, at_or_after);
  const auto hi = std::lower_bound(lo, table.end(), q.take->t_to_s + kTolS, at_or_after);
  if (hi - lo < 2) {
    throw Error(kComponent,
                StrCat(q.clip->path.string(), ": take ", q.take->id, ": ", hi - lo,
                       " frame(s) between t_from_s ", q.take->t_from_s, " and t_to_s ",
                       q.take->t_to_s, " s (the recording's ", table.size(), " frames run from ",
                       table.front().pts_s, " to ", table.back().pts_s, " s)"));
  }
  return {static_cast<size_t>(lo - table.begin()), static_cast<size_t>(hi - lo)};
}

// The clip's soundtrack, or the take's slice of its recording's, with the decoder's damage.
media::AudioBuffer SeqAudio(const Seq& q, const BuildOptions& o, media::DecodeDamage* damage) {
  if (q.take) return ReadTakeAudio(q, damage);
  media::AudioReaderOptions ao;
  ao.mono = true;
  ao.sample_rate_hz = o.audio_rate_hz;
  media::AudioStreamInfo audio_info;
  media::AudioBuffer audio = media::ReadAudio(q.clip->path.string(), ao, &audio_info);
  *damage = audio_info.damage;
  return audio;
}

void WriteEntry(Seq& q, const BuildOptions& o, const fs::path& path, int decoder_threads) {
  const ClipSpec& c = *q.clip;
  media::VideoReaderOptions open_options;
  open_options.threads = decoder_threads;
  media::VideoReader reader(c.path.string(), open_options);
  const media::VideoStreamInfo& vi = reader.info();
  if (q.recording) reader.UseTimestamps(RecordingTimestamps(q));
  const auto& table = reader.Timestamps();
  if (table.size() < 2)
    throw Error(kComponent, StrCat(c.path.string(), ": has ", table.size(), " video frame(s)"));
  const FrameSpan span = SeqFrames(q, table);
  const EntryGeometry g = SetFrameOutput(c, o, &reader);
  if (q.take) reader.Seek(table[span.first].pts_s);
  media::DecodeDamage audio_damage;
  const media::AudioBuffer audio = SeqAudio(q, o, &audio_damage);

  AtomicFile file(path);
  {
    h5::Handle f = h5::CreateFile(file.temp_path());
    const bool labelled = FromLabeller(q, o);
    std::vector<cv::Mat> frames;
    const std::vector<double> pts =
        WriteVideo(f.get(), &reader, g, span.count, q.take != nullptr, o.compression_level,
                   c.path.string(), labelled ? &frames : nullptr);
    media::DecodeDamage damage = reader.damage();
    damage.Add(audio_damage);
    CheckDecodeDamage(c.path.string(), damage, o.max_decode_errors);
    if (pts.size() != span.count) {
      throw Error(kComponent, StrCat(c.path.string(), ": inconsistent: ", pts.size(),
                                     " frames decode but the container lists ", span.count,
                                     q.take ? StrCat(" in take ", q.take->id) : std::string()));
    }
    // A take's window, read after a seek, frame for frame the container's: a frame the decoder
    // refused would shift every later one, and the truth's frame indices with them. (A whole
    // clip's PTS are the reader's own, estimated where the container has none.)
    for (size_t i = 0; q.take && i < pts.size(); ++i) {
      if (std::abs(pts[i] - table[span.first + i].pts_s) > 0.25e-3) {
        throw Error(kComponent,
                    StrCat(c.path.string(), ": frame ", span.first + i, " decodes with PTS ",
                           pts[i], " s but the container lists ", table[span.first + i].pts_s,
                           " s (a frame missing from the decode)"));
      }
    }
    h5::WriteSmall(f.get(), "video_pts", H5T_NATIVE_DOUBLE, {hsize_t(pts.size())}, pts.data());
    WriteAudio(f.get(), audio, o.compression_level);
    const bool has_masks = labelled ? WriteLabels(f.get(), q, o, frames, pts, audio)
                                    : WriteMasks(f.get(), q, pts, vi, g, o.compression_level);
    WriteEntryAttrs(f.get(), pts.size(), g, o, vi, audio, has_masks, damage);
    if (q.take) {  // where the take lies in its recording (its truth's frame indices)
      h5::SetAttr(f.get(), "recording_first_frame", static_cast<int64_t>(span.first));
      h5::SetAttr(f.get(), "recording_frames", static_cast<int64_t>(table.size()));
    }
    h5::FlushFile(f.get(), file.temp_path());
  }
  file.Commit();
}

}  // namespace

// Each entry's SHA-256 is recorded beside it (<key>.h5.sha256) once the entry is complete. An
// entry is reused only while its bytes still hash to that: one damaged on disk, half copied or
// edited is decoded again, never copied into a dataset (where avd-eval would fail much later).
namespace {
fs::path EntryHashPath(const fs::path& entry) { return fs::path(entry.string() + ".sha256"); }

}  // namespace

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

namespace {
std::string EntryKey(const Seq& q, const std::string& clip_sha, const BuildOptions& o) {
  json k = {{"format", kEntryFormat},
            {"clip_sha256", clip_sha},
            {"frames", BuildConfigJson(o)["frames"]},
            {"audio_rate_hz", o.audio_rate_hz},
            {"compression_level", o.compression_level}};
  if (q.clip->anchor_pixel)
    k["anchor_pixel"] = {q.clip->anchor_pixel->x(), q.clip->anchor_pixel->y()};
  if (const std::optional<fs::path> masks = TruthMasks(q)) k["masks_sha256"] = Sha256File(*masks);
  if (q.take) {
    k["take"] = {q.take->id, q.take->t_from_s, q.take->t_to_s};
    k["take_audio_format"] = kTakeAudioFormat;
  }
  // The labeller sees the temperature, device and material too.
  if (FromLabeller(q, o)) {
    k["labeller"] = {
        {"name", o.labeller.name},
        {"version", o.labeller.version},
        {"temperature_c", q.attrs.value("temperature_c", 20.0)},
        {"range_m", q.attrs.value("range_m", json(nullptr))},
        {"device", {q.attrs.value("device_make", ""), q.attrs.value("device_model", "")}},
        {"material", q.clip->material}};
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
  // A take's: the recording's events within its frames, their frames counted from its first.
  const int64_t first = h5::HasAttr(entry.get(), "recording_first_frame")
                            ? h5::GetAttrInt(entry.get(), "recording_first_frame")
                            : 0;
  const int64_t frames = h5::GetAttrInt(entry.get(), "frames");
  for (json t : (*q.truth_clip)["events"]) {
    if (q.take) {
      const int64_t fe = t["frame_e"].get<int64_t>() - first,
                    fs = t["frame_s"].get<int64_t>() - first;
      if (fe < 0 || fs >= frames) continue;
      t["recording_index"] = t["index"];
      t["index"] = rows.size();
      t["frame_e"] = fe;
      t["frame_s"] = fs;
    }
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
}  // namespace

// The labeller's events of a clip without truth (estimated times, truth = 0) with the sequence's
// range, depth, material and object: the lidar's for the anchor, which every bounce lands near.
json LabelledEvents(const Seq& q, const h5::Handle& entry) {
  json rows = json::array();
  if (!h5::HasAttr(entry.get(), "label_events")) return rows;
  const json events = json::parse(h5::GetAttrString(entry.get(), "label_events"));
  const auto number = [&](const char* k) {
    return q.attrs.contains(k) && q.attrs[k].is_number() ? q.attrs[k].get<double>() : 0.0;
  };
  for (const json& j : events) {
    EventRecord e = EventFromJson(j);
    e.sequence = q.id;
    e.truth = false;
    e.range_m = number("range_m");
    e.depth_m = number("depth_m");
    e.temperature_c = number("temperature_c");
    e.material = q.clip->material;
    e.object = q.clip->object;
    rows.push_back(ToJson(e));
  }
  return rows;
}

// The decoded entry of one clip and what the dataset records of it, or why it is rejected.
json ProcessClip(Seq& q, const fs::path& cache, const BuildOptions& o, int decoder_threads,
                 fs::path* entry_out, bool* reused) {
  std::error_code ec;
  if (!q.geometry_error.empty()) throw Error(kComponent, q.geometry_error);
  if (!fs::exists(q.clip->path, ec))
    throw Error(kComponent, StrCat(q.clip->path.string(), ": no such file"));
  ZedBaseline(*q.session, *q.clip, o, &q);
  const std::string sha = SourceSha256(q);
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
    if (q.take) SliceRecordingAudio(q, cache, o);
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
  m["events"] = q.truth_clip ? TruthEvents(q, f) : LabelledEvents(q, f);
  m["attrs"]["mask_source"] = h5::HasAttr(f.get(), "mask_source")
                                  ? h5::GetAttrString(f.get(), "mask_source")
                              : h5::GetAttrInt(f.get(), "has_masks") == 1 ? "truth"
                                                                          : "none";
  if (!q.zed_missing.empty()) {
    m["zed_missing"] = {{"sequence", q.id},
                        {"path", q.session->name + "/" + q.clip->zed_depth_rel},
                        {"reason", q.zed_missing}};
  }
  *entry_out = entry;
  return m;
}

}  // namespace avd::dataset::build_detail
