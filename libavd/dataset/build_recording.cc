// A long recording cut into takes (docs/dataset.md, "Long recordings"): the recording is hashed
// once and its soundtrack decoded once, in blocks, into one cache file that holds each take's
// audio on the recording's clock; each take's entry then reads its own slice.
#include <algorithm>
#include <cmath>
#include <functional>
#include <optional>

#include "libavd/core/error.h"
#include "libavd/core/hash.h"
#include "libavd/core/paths.h"
#include "libavd/dataset/build_internal.h"
#include "libavd/dataset/h5.h"
#include "libavd/media/audio_reader.h"
#include "libavd/media/video_reader.h"

namespace fs = std::filesystem;

namespace avd::dataset::build_detail {
namespace {
constexpr double kBlockS = 10.0;  // decoded at a time (AudioBlockReader)
// Resampling a slice on its own: this much more is resampled on each side and cut away, so the
// filter's edges lie outside the take.
constexpr double kResampleMarginS = 0.05;

// One take's samples at the native rate, gathered as blocks go by, and the decoder's damage in
// the blocks it overlaps (not the whole recording's: a concealed packet at minute 9 says
// nothing of a take at minute 1).
struct Gather {
  const TakeSpec* take = nullptr;
  double from_s = 0, to_s = 0;  // what is kept (the margin included when resampling)
  media::AudioBuffer native;
  media::DecodeDamage damage;
};

// The samples [lo, hi) of `a` whose times lie in [from_s, to_s], both ends included.
std::pair<int64_t, int64_t> SamplesWithin(const media::AudioBuffer& a, double from_s, double to_s) {
  const double rate = a.sample_rate_hz;
  const auto n = a.frames();
  return {
      std::clamp<int64_t>(static_cast<int64_t>(std::ceil((from_s - a.t0_s) * rate - 1e-6)), 0, n),
      std::clamp<int64_t>(static_cast<int64_t>(std::floor((to_s - a.t0_s) * rate + 1e-6)) + 1, 0,
                          n)};
}

// Keeps the part of `block` inside [g.from_s, g.to_s].
void Keep(const media::AudioBuffer& block, Gather* g) {
  const int rate = block.sample_rate_hz;
  const auto [lo, hi] = SamplesWithin(block, g->from_s, g->to_s);
  if (hi <= lo) return;
  if (g->native.samples.empty()) {
    g->native.sample_rate_hz = rate;
    g->native.channels = 1;
    g->native.t0_s = block.t0_s + static_cast<double>(lo) / rate;
  }
  g->native.samples.insert(g->native.samples.end(), block.samples.begin() + lo,
                           block.samples.begin() + hi);
}

// The take's audio at `rate_hz`: its samples from the take's first frame to its last.
media::AudioBuffer Finish(const Gather& g, int rate_hz) {
  if (g.native.samples.empty() || g.native.sample_rate_hz == rate_hz) return g.native;
  const media::AudioBuffer r = media::Resample(g.native, rate_hz);
  media::AudioBuffer out = r;
  out.samples.clear();
  const auto [lo, hi] = SamplesWithin(r, g.take->t_from_s, g.take->t_to_s);
  if (hi > lo) out.samples.assign(r.samples.begin() + lo, r.samples.begin() + hi);
  out.t0_s = r.t0_s + static_cast<double>(lo) / rate_hz;
  return out;
}

void WriteTake(hid_t f, const Gather& g, int rate_hz, int level) {
  const media::AudioBuffer a = Finish(g, rate_hz);
  h5::Handle group = h5::CreateGroup(f, g.take->id);
  h5::SetAttr(group.get(), "t0_s", a.t0_s);
  h5::SetAttr(group.get(), "samples", static_cast<int64_t>(a.samples.size()));
  h5::SetAttr(group.get(), "decode_damaged_frames", g.damage.damaged_frames);
  h5::SetAttr(group.get(), "decode_refused_packets", g.damage.refused_packets);
  if (!g.damage.first.empty()) h5::SetAttr(group.get(), "decode_damage_first", g.damage.first);
  if (!a.samples.empty()) h5::WriteFloats(group.get(), "audio", a.samples, level);
}

// What the reader's damage counts gained since `before`.
media::DecodeDamage Gained(const media::DecodeDamage& now, const media::DecodeDamage& before) {
  media::DecodeDamage d;
  d.damaged_frames = now.damaged_frames - before.damaged_frames;
  d.refused_packets = now.refused_packets - before.refused_packets;
  if (d.total() > 0) d.first = now.first;
  return d;
}

// The last `seconds` of `block`: a take opened in the next block may reach back into it (its
// resampling margin).
media::AudioBuffer Tail(const media::AudioBuffer& block, double seconds) {
  media::AudioBuffer t = block;
  const auto keep = std::min<int64_t>(
      block.frames(), static_cast<int64_t>(std::ceil(seconds * block.sample_rate_hz)) + 1);
  t.samples.assign(block.samples.end() - keep, block.samples.end());
  t.t0_s = block.t0_s + static_cast<double>(block.frames() - keep) / block.sample_rate_hz;
  return t;
}

// Decodes the recording's soundtrack once, a block at a time, into `path`: a group per take
// with its mono samples at o.audio_rate_hz and the time of the first. Memory holds a block and
// the take being gathered, never the track.
void WriteTakeAudio(const Recording& rec, const BuildOptions& o, const fs::path& path) {
  const ClipSpec& c = *rec.clip;
  media::AudioBlockReader reader(c.path.string());
  AtomicFile file(path);
  {
    h5::Handle f = h5::CreateFile(file.temp_path());
    const int native_hz = reader.info().sample_rate_hz;
    const auto block_frames = static_cast<int64_t>(kBlockS * native_hz);
    const double margin_s = native_hz != o.audio_rate_hz ? kResampleMarginS : 0;
    size_t next = 0;
    std::optional<Gather> g;
    media::AudioBuffer block, tail;
    media::DecodeDamage seen;
    bool more = true;
    while (more) {
      more = reader.Next(block_frames, &block);
      const media::DecodeDamage gained = Gained(reader.info().damage, seen);
      seen = reader.info().damage;
      // Every take that ends before this block does (or the track) is complete.
      const double block_end_s = more ? block.t0_s + block.duration_s() : INFINITY;
      for (; next < c.takes.size(); ++next) {
        const TakeSpec& t = c.takes[next];
        if (!g) {
          g = Gather{&t, t.t_from_s - margin_s, t.t_to_s + margin_s, {}, {}};
          if (!tail.samples.empty()) Keep(tail, &*g);
        }
        if (more) Keep(block, &*g);
        g->damage.Add(gained);
        if (g->to_s >= block_end_s) break;
        WriteTake(f.get(), *g, o.audio_rate_hz, o.compression_level);
        g.reset();
      }
      if (more && margin_s > 0) tail = Tail(block, margin_s);
    }
    const media::AudioStreamInfo& info = reader.info();
    h5::SetAttr(f.get(), "format", static_cast<int64_t>(kTakeAudioFormat));
    h5::SetAttr(f.get(), "audio_rate", static_cast<int64_t>(o.audio_rate_hz));
    h5::SetAttr(f.get(), "native_rate", static_cast<int64_t>(info.sample_rate_hz));
    h5::FlushFile(f.get(), file.temp_path());
  }
  file.Commit();
}
}  // namespace

void Once::Run(const std::function<void()>& work) {
  const std::lock_guard<std::mutex> lock(mu_);
  if (!done_) {
    try {
      work();
    } catch (...) {
      error_ = std::current_exception();
    }
    done_ = true;
  }
  if (error_) std::rethrow_exception(error_);
}

std::string SourceSha256(Seq& q) {
  if (!q.recording) return Sha256File(q.clip->path);
  Recording& rec = *q.recording;
  rec.hashed.Run([&] { rec.sha256 = Sha256File(rec.clip->path); });
  return rec.sha256;
}

std::shared_ptr<const std::vector<media::FrameTimestamp>> RecordingTimestamps(Seq& q) {
  Recording& rec = *q.recording;
  rec.scanned.Run([&] {
    rec.timestamps = std::make_shared<const std::vector<media::FrameTimestamp>>(
        media::ScanVideoTimestamps(rec.clip->path.string()));
  });
  return rec.timestamps;
}

void SliceRecordingAudio(Seq& q, const fs::path& cache, const BuildOptions& o) {
  Recording& rec = *q.recording;
  const std::string sha = SourceSha256(q);
  rec.sliced.Run([&] {
    json windows = json::array();
    for (const TakeSpec& t : rec.clip->takes) windows.push_back({t.id, t.t_from_s, t.t_to_s});
    const json key = {{"format", kTakeAudioFormat},
                      {"clip_sha256", sha},
                      {"audio_rate_hz", o.audio_rate_hz},
                      {"compression_level", o.compression_level},
                      {"takes", windows}};
    const fs::path path = cache / (Sha256Hex(key.dump()) + ".audio.h5");
    if (!o.use_cache || IntactEntry(path).empty()) {
      WriteTakeAudio(rec, o, path);
      RecordEntryHash(path);
    }
    rec.audio = path;
  });
}

media::AudioBuffer ReadTakeAudio(const Seq& q, media::DecodeDamage* damage) {
  const std::string where = StrCat(q.recording->audio.string(), " (", q.id, ")");
  h5::Handle f = h5::OpenFile(q.recording->audio);
  h5::Handle g = h5::OpenGroup(f.get(), q.take->id);
  media::AudioBuffer a;
  a.sample_rate_hz = static_cast<int>(h5::GetAttrInt(f.get(), "audio_rate"));
  a.channels = 1;
  a.t0_s = h5::GetAttrDouble(g.get(), "t0_s");
  a.samples.resize(static_cast<size_t>(h5::GetAttrInt(g.get(), "samples")));
  if (a.samples.size() < 2) {
    throw Error(kComponent, StrCat(q.recording->clip->path.string(), ": take ", q.take->id,
                                   ": the soundtrack holds no audio between ", q.take->t_from_s,
                                   " and ", q.take->t_to_s, " s"));
  }
  h5::Handle d = h5::OpenDataset(g.get(), "audio");
  h5::ReadFloatRange(d.get(), 0, a.samples.size(), a.samples.data(), where);
  damage->damaged_frames = h5::GetAttrInt(g.get(), "decode_damaged_frames");
  damage->refused_packets = h5::GetAttrInt(g.get(), "decode_refused_packets");
  if (h5::HasAttr(g.get(), "decode_damage_first"))
    damage->first = h5::GetAttrString(g.get(), "decode_damage_first");
  return a;
}

}  // namespace avd::dataset::build_detail
