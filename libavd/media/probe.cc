#include "libavd/media/probe.h"

extern "C" {
#include <libavutil/pixdesc.h>
}

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "libavd/core/error.h"
#include "libavd/core/stats.h"
#include "libavd/media/audio_reader.h"
#include "libavd/media/ffmpeg_util.h"
#include "libavd/media/video_reader.h"

namespace fs = std::filesystem;

namespace avd::media {
namespace {
constexpr const char* kComponent = "media.probe";
using internal::FormatPtr;
using internal::OpenInput;
using internal::TicksToSeconds;

std::string Tag(const std::map<std::string, std::string>& tags,
                std::initializer_list<const char*> keys) {
  for (const char* k : keys) {
    const auto it = tags.find(k);
    if (it != tags.end() && !it->second.empty()) return it->second;
  }
  return "";
}

bool HasStream(const AVFormatContext* fmt, AVMediaType type) {
  for (unsigned i = 0; i < fmt->nb_streams; ++i) {
    if (fmt->streams[i]->codecpar->codec_type == type &&
        !(fmt->streams[i]->disposition & AV_DISPOSITION_ATTACHED_PIC)) {
      return true;
    }
  }
  return false;
}

std::string Ms(double s) { return StrCat(std::round(s * 1e6) / 1e3, " ms"); }

std::string DamageWarning(const char* stream, const DecodeDamage& d) {
  return StrCat("the ", stream, " decoder reported damage: errors concealed in ", d.damaged_frames,
                " frame(s), ", d.refused_packets, " packet(s) refused (first: ", d.first,
                "); what those frames show or sound like is partly invented, so timing from this "
                "clip is not to be trusted");
}

// Decodes every frame (to a tiny gray image: the pixels do not matter) and keeps what the
// decoder reported damaged: flipped bits in H.264 decode "fine" with concealed macroblocks.
void CountDecodeDamage(VideoReader* reader, VideoProbe* v, std::vector<std::string>* warnings) {
  VideoReaderOptions tiny;
  tiny.pixel_format = PixelFormat::kGray;
  tiny.width = 16;
  tiny.height = 16;
  reader->SetOutput(tiny);
  VideoFrame f;
  while (reader->Read(&f)) ++v->decoded_frames;
  v->decoded = true;
  v->damage = reader->damage();
  if (!v->damage.clean()) warnings->push_back(DamageWarning("video", v->damage));
  if (v->decoded_frames != v->frames) {
    warnings->push_back(StrCat("the video decodes to ", v->decoded_frames,
                               " frame(s) but the container lists ", v->frames));
  }
}

void FillVideo(const std::string& path, const ProbeOptions& options, VideoProbe* v,
               std::vector<std::string>* warnings) {
  VideoReader reader(path);  // opens the decoder: an undecodable stream fails here
  const VideoStreamInfo& info = reader.info();
  v->stream_index = info.stream_index;
  v->codec = info.codec;
  v->width = info.width;
  v->height = info.height;
  v->rotation_deg = info.rotation_deg;
  v->time_base = info.time_base;
  v->fps_nominal = info.nominal_fps;
  {
    FormatPtr fmt = OpenInput(path, kComponent);
    const AVStream* st = fmt->streams[info.stream_index];
    const AVCodecParameters* par = st->codecpar;
    if (const char* p = avcodec_profile_name(par->codec_id, par->profile)) v->profile = p;
    if (const char* pf = av_get_pix_fmt_name(static_cast<AVPixelFormat>(par->format)))
      v->pix_fmt = pf;
    v->fps_r = st->r_frame_rate.den ? av_q2d(st->r_frame_rate) : 0.0;
    v->bit_rate = par->bit_rate;
    if (st->duration != AV_NOPTS_VALUE) v->duration_s = TicksToSeconds(st->duration, st->time_base);
  }
  std::vector<FrameTimestamp> ts = reader.Timestamps();
  v->frames = static_cast<int64_t>(ts.size());
  if (ts.empty()) {
    warnings->push_back("the video stream has no frames");
    return;
  }
  v->key_frames =
      std::count_if(ts.begin(), ts.end(), [](const FrameTimestamp& t) { return t.key; });
  v->estimated_pts_frames =
      std::count_if(ts.begin(), ts.end(), [](const FrameTimestamp& t) { return t.pts_estimated; });
  if (v->estimated_pts_frames > 0) {
    warnings->push_back(StrCat(v->estimated_pts_frames,
                               " frame(s) have no timestamp in the container ",
                               "nor from FFmpeg; their PTS is extrapolated from the frame before"));
  }
  v->start_s = ts.front().pts_s;
  v->end_s = ts.back().pts_s;
  if (ts.size() >= 2) {
    std::vector<int64_t> d;
    d.reserve(ts.size() - 1);
    for (size_t i = 1; i < ts.size(); ++i) d.push_back(ts[i].pts - ts[i - 1].pts);
    const auto [mn, mx] = std::minmax_element(d.begin(), d.end());
    v->frame_duration_min_s = info.time_base.seconds(*mn);
    v->frame_duration_max_s = info.time_base.seconds(*mx);
    v->vfr = *mn != *mx;
    v->fps_measured = static_cast<double>(ts.size() - 1) / (v->end_s - v->start_s);
    std::vector<int64_t> sorted = d;
    const int64_t median = UpperMedian(sorted);
    int64_t gaps = 0;
    size_t worst = 0;
    for (size_t i = 0; i < d.size(); ++i) {
      if (2 * d[i] > 3 * median) {
        ++gaps;
        if (d[i] > d[worst] || 2 * d[worst] <= 3 * median) worst = i;
      }
    }
    if (gaps > 0) {
      warnings->push_back(
          StrCat(gaps, " frame interval(s) longer than 1.5 frames (dropped frames?); the ",
                 "longest is ", Ms(info.time_base.seconds(d[worst])), " after frame ", worst,
                 " at ", ts[worst].pts_s, " s"));
    }
    if (v->duration_s <= 0.0)
      v->duration_s = v->end_s - v->start_s + info.time_base.seconds(median);
  }
  if (options.frames) v->timestamps = std::move(ts);
  if (options.decode) CountDecodeDamage(&reader, v, warnings);
}

void FillAudio(const std::string& path, AudioProbe* a, std::vector<std::string>* warnings) {
  AudioStreamInfo info;
  const AudioBuffer buf = ReadAudio(path, {}, &info);
  a->stream_index = info.stream_index;
  a->codec = info.codec;
  a->profile = info.profile;
  a->sample_rate_hz = info.sample_rate_hz;
  a->channels = info.channels;
  a->channel_layout = info.channel_layout;
  a->time_base = info.time_base;
  a->start_s = buf.t0_s;
  a->samples = buf.frames();
  a->duration_s = buf.duration_s();
  a->first_packet_pts = info.first_packet_pts;
  a->skip_start_samples = info.skip_start_samples;
  a->skip_end_samples = info.skip_end_samples;
  a->edit_trim_end_samples = info.edit_trim_end_samples;
  a->initial_padding = info.initial_padding;
  a->gap_samples = info.gap_samples;
  a->damage = info.damage;
  if (!a->damage.clean()) warnings->push_back(DamageWarning("audio", a->damage));
  if (info.gap_samples > 0) {
    warnings->push_back(StrCat("audio timestamps jump forward: ", info.gap_samples,
                               " samples of silence were inserted to keep time"));
  }
  if (info.overlap_samples > 0) {
    warnings->push_back(StrCat("audio timestamps run backwards: ", info.overlap_samples,
                               " overlapping samples were dropped"));
  }
}
}  // namespace

int64_t ProbeResult::decode_errors() const {
  return (video ? video->damage.total() : 0) + (audio ? audio->damage.total() : 0);
}

std::optional<double> ProbeResult::av_offset_s() const {
  if (!video || !audio || video->frames == 0) return std::nullopt;
  return audio->start_s - video->start_s;
}

ProbeResult Probe(const std::string& path, const ProbeOptions& options) {
  ProbeResult r;
  r.path = path;
  {
    FormatPtr fmt = OpenInput(path, kComponent);
    r.size_bytes = static_cast<int64_t>(fs::file_size(path));
    r.format = fmt->iformat->name;
    if (fmt->iformat->long_name) r.format_long = fmt->iformat->long_name;
    if (fmt->duration != AV_NOPTS_VALUE)
      r.duration_s = static_cast<double>(fmt->duration) / AV_TIME_BASE;
    r.bit_rate = fmt->bit_rate;
    const AVDictionaryEntry* e = nullptr;
    while ((e = av_dict_get(fmt->metadata, "", e, AV_DICT_IGNORE_SUFFIX)))
      r.tags[e->key] = e->value;
    r.make = Tag(r.tags, {"com.apple.quicktime.make", "make", "com.android.manufacturer"});
    r.model = Tag(r.tags, {"com.apple.quicktime.model", "model", "com.android.model"});
    r.software = Tag(r.tags, {"com.apple.quicktime.software", "com.android.version", "software"});
    r.creation_date = Tag(r.tags, {"com.apple.quicktime.creationdate", "creation_time"});
    r.location = Tag(r.tags, {"com.apple.quicktime.location.ISO6709", "location"});
    if (HasStream(fmt.get(), AVMEDIA_TYPE_VIDEO)) r.video.emplace();
    if (HasStream(fmt.get(), AVMEDIA_TYPE_AUDIO)) r.audio.emplace();
  }
  if (r.video)
    FillVideo(path, options, &*r.video, &r.warnings);
  else
    r.warnings.push_back("no video stream: flash-to-bang timing needs the video");
  if (r.audio)
    FillAudio(path, &*r.audio, &r.warnings);
  else
    r.warnings.push_back("no audio stream: flash-to-bang timing needs the sound");

  if (r.video && r.video->frames > 1) {
    const bool apple = r.make == "Apple";
    if (r.video->fps_measured < 100.0) {
      std::string w = StrCat("video runs at ", std::round(r.video->fps_measured * 100) / 100,
                             " fps, not slow motion: a frame lasts ",
                             Ms(1.0 / r.video->fps_measured), " and ms-level timing needs 240 fps");
      if (apple) {
        w += "; a slow-motion clip shared from the Photos app is re-timed to 30 fps (the ramp "
             "lives in a sidecar .AAE): use the unmodified original";
      }
      r.warnings.push_back(w);
    }
  }
  // An edited Photos clip keeps its edits in IMG_1234.AAE next to IMG_1234.MOV.
  const fs::path p(path);
  for (const char* ext : {".AAE", ".aae"}) {
    fs::path aae = p;
    aae.replace_extension(ext);
    std::error_code ec;
    if (fs::exists(aae, ec)) {
      r.warnings.push_back(
          StrCat("found Photos edits in ", aae.filename().string(),
                 ": exports of this clip are re-timed; the file given here is the one measured"));
      break;
    }
  }
  return r;
}

namespace {
nlohmann::json DamageJson(const DecodeDamage& d) {
  return {{"damaged_frames", d.damaged_frames},
          {"refused_packets", d.refused_packets},
          {"first", d.first}};
}
}  // namespace

nlohmann::json ProbeToJson(const ProbeResult& r, bool with_frames) {
  using nlohmann::json;
  json j;
  j["file"] = r.path;
  j["size_bytes"] = r.size_bytes;
  j["container"] = {{"format", r.format},
                    {"format_long", r.format_long},
                    {"duration_s", r.duration_s},
                    {"bit_rate", r.bit_rate},
                    {"tags", r.tags}};
  j["device"] = {{"make", r.make},
                 {"model", r.model},
                 {"software", r.software},
                 {"creation_date", r.creation_date},
                 {"location", r.location}};
  if (r.video) {
    const VideoProbe& v = *r.video;
    j["video"] = {{"stream_index", v.stream_index},
                  {"codec", v.codec},
                  {"profile", v.profile},
                  {"width", v.width},
                  {"height", v.height},
                  {"pix_fmt", v.pix_fmt},
                  {"rotation_deg", v.rotation_deg},
                  {"time_base", v.time_base.str()},
                  {"fps_nominal", v.fps_nominal},
                  {"fps_r", v.fps_r},
                  {"fps_measured", v.fps_measured},
                  {"vfr", v.vfr},
                  {"frame_duration_min_s", v.frame_duration_min_s},
                  {"frame_duration_max_s", v.frame_duration_max_s},
                  {"frames", v.frames},
                  {"key_frames", v.key_frames},
                  {"estimated_pts_frames", v.estimated_pts_frames},
                  {"start_s", v.start_s},
                  {"end_s", v.end_s},
                  {"duration_s", v.duration_s},
                  {"bit_rate", v.bit_rate}};
    if (v.decoded) {
      j["video"]["decoded_frames"] = v.decoded_frames;
      j["video"]["decode_errors"] = DamageJson(v.damage);
    }
  } else {
    j["video"] = nullptr;
  }
  if (r.audio) {
    const AudioProbe& a = *r.audio;
    j["audio"] = {{"stream_index", a.stream_index},
                  {"codec", a.codec},
                  {"profile", a.profile},
                  {"sample_rate", a.sample_rate_hz},
                  {"channels", a.channels},
                  {"channel_layout", a.channel_layout},
                  {"time_base", a.time_base.str()},
                  {"start_s", a.start_s},
                  {"samples", a.samples},
                  {"duration_s", a.duration_s},
                  {"first_packet_pts", a.first_packet_pts},
                  {"priming_samples", a.skip_start_samples},
                  {"skip_start_samples", a.skip_start_samples},
                  {"skip_end_samples", a.skip_end_samples},
                  {"edit_trim_end_samples", a.edit_trim_end_samples},
                  {"initial_padding", a.initial_padding},
                  {"gap_samples", a.gap_samples},
                  {"decode_errors", DamageJson(a.damage)}};
  } else {
    j["audio"] = nullptr;
  }
  const auto off = r.av_offset_s();
  j["av_offset_s"] = off ? json(*off) : json(nullptr);
  j["decode_errors"] = r.decode_errors();
  j["warnings"] = r.warnings;
  if (with_frames && r.video) {
    json frames = json::array();
    for (size_t i = 0; i < r.video->timestamps.size(); ++i) {
      const FrameTimestamp& t = r.video->timestamps[i];
      json fr = {{"index", i}, {"pts", t.pts}, {"pts_s", t.pts_s}, {"key", t.key}};
      if (t.pts_estimated) fr["pts_estimated"] = true;
      frames.push_back(std::move(fr));
    }
    j["frames"] = std::move(frames);
  }
  return j;
}

}  // namespace avd::media
