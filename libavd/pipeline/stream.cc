#include "libavd/pipeline/stream.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <future>

#include "libavd/core/air.h"
#include "libavd/core/error.h"
#include "libavd/core/progress.h"
#include "libavd/media/audio_reader.h"
#include "libavd/media/video_reader.h"

namespace avd::pipeline {
namespace {
constexpr const char* kComponent = "pipeline.stream";
}  // namespace

void StreamOptions::Check() const {
  const bool ok = before_s >= 0 && after_s >= 0 && calibrated_margin_s >= 0 && seek_after_s >= 0 &&
                  max_window_s > before_s + after_s && audio_lead_s >= 0 && audio_tail_s >= 0;
  if (!ok) {
    throw Error(kComponent,
                "before_s, after_s, margins and audio spans must be >= 0, max_window_s longer "
                "than before_s + after_s",
                ErrorKind::kUsage);
  }
}

std::vector<StreamWindow> PlanStreamWindows(const std::vector<AudioCandidate>& candidates,
                                            const PipelineOptions& po, const Calibration& cal,
                                            const Sequence& like, const StreamOptions& so) {
  // Sound lags light by range (1/v - 1/c) (paper §III) plus the device offset.
  const double lag_max_s =
      po.max_range_m * (1.0 / SpeedOfSound(like.temperature_c) - 1.0 / kSpeedOfLight_m_s);
  std::vector<StreamWindow> out;
  double last_t = 0;
  for (const AudioCandidate& c : candidates) {
    double off_lo = po.uncalibrated_t_hw_min_s, off_hi = po.uncalibrated_t_hw_max_s;
    if (cal.calibrated) {
      const double off = cal.OffsetAt(like.device, like.material, c.t_s);
      off_lo = off - so.calibrated_margin_s;
      off_hi = off + so.calibrated_margin_s;
    }
    const double from = c.t_s - off_hi - lag_max_s - so.before_s;
    const double to = c.t_s - off_lo + so.after_s;
    if (!out.empty() && from <= out.back().video_to_s &&
        to - out.back().video_from_s <= so.max_window_s) {
      out.back().video_to_s = std::max(out.back().video_to_s, to);
      ++out.back().candidates;
    } else {
      if (!out.empty()) {  // the boundary midway between the two windows' nearest sounds
        const double mid = 0.5 * (last_t + c.t_s);
        out.back().owns_to_s = mid;
        out.push_back({from, to, mid, 0, 1});
      } else {
        out.push_back({from, to, -1e300, 0, 1});
      }
    }
    last_t = c.t_s;
  }
  if (!out.empty()) out.back().owns_to_s = 1e300;
  return out;
}

namespace {

// The soundtrack, mono at the analysis rate.
media::AudioBuffer ReadSoundtrack(const std::string& path, int rate_hz,
                                  media::AudioStreamInfo* info) {
  media::AudioReaderOptions ao;
  ao.mono = true;
  ao.sample_rate_hz = rate_hz;
  return media::ReadAudio(path, ao, info);
}

// The frames of one window at a time, in slots reused from window to window: a fresh frame's
// first touch costs page faults (0.6 ms of a 480x270 frame here, three times its decoding).
class FramePool {
 public:
  FramePool(cv::Size size, int type) : size_(size), type_(type) {}
  const cv::Mat& Slot(size_t i) {
    while (slots_.size() <= i) slots_.emplace_back(size_, type_);
    return slots_[i];
  }

 private:
  cv::Size size_;
  int type_;
  std::vector<cv::Mat> slots_;
};

// One window as a Sequence: its frames (in the pool's slots), their PTS, and the soundtrack's
// samples around them with the time of the first.
Sequence WindowSequence(media::VideoReader* reader, FramePool* pool,
                        const media::AudioBuffer& audio, const Sequence& like,
                        const StreamWindow& w, const StreamOptions& so, int64_t* decoded,
                        double* last_pts_s) {
  Sequence s;
  s.id = like.id;
  s.temperature_c = like.temperature_c;
  s.device = like.device;
  s.material = like.material;
  s.focal_px = like.focal_px;
  s.principal_px = like.principal_px;
  s.source_size = like.source_size;
  if (*last_pts_s < w.video_from_s && w.video_from_s - *last_pts_s < so.seek_after_s)
    reader->SkipTo(w.video_from_s);
  else
    reader->Seek(w.video_from_s);
  media::VideoFrame f;
  while (reader->Read(&f, pool->Slot(s.frames.size()))) {
    ++*decoded;
    *last_pts_s = f.pts_s;
    if (f.pts_s > w.video_to_s) break;  // past the window: a later window seeks back to it
    s.frames.push_back(f.image);
    s.pts_s.push_back(f.pts_s);
  }
  const double rate = audio.sample_rate_hz;
  const auto n = static_cast<int64_t>(audio.samples.size());
  const int64_t i0 = std::clamp<int64_t>(
      static_cast<int64_t>(std::floor((w.video_from_s - so.audio_lead_s - audio.t0_s) * rate)), 0,
      n);
  const int64_t i1 = std::clamp<int64_t>(
      static_cast<int64_t>(std::ceil((w.video_to_s + so.audio_tail_s - audio.t0_s) * rate)), i0, n);
  s.audio.assign(audio.samples.begin() + i0, audio.samples.begin() + i1);
  s.audio_rate = audio.sample_rate_hz;
  s.audio_t0_s = audio.t0_s + static_cast<double>(i0) / rate;
  return s;
}

// The window's events that are its own (their sound in its share of the recording), moved onto
// the recording's frame indices; the notes prefixed with the window.
void Gather(const PipelineResult& r, const StreamWindow& w, int64_t first_frame,
            PipelineResult* out) {
  for (Event e : r.events) {
    if (e.t_audio_s < w.owns_from_s || e.t_audio_s >= w.owns_to_s) continue;
    e.frame_e += static_cast<int>(first_frame);
    e.frame_s += static_cast<int>(first_frame);
    out->events.push_back(std::move(e));
  }
  out->visual_candidates += r.visual_candidates;
  out->audio_candidates += r.audio_candidates;
  for (const std::string& note : r.notes)
    out->notes.push_back(StrCat("window ", w.video_from_s, "-", w.video_to_s, " s: ", note));
}

}  // namespace

StreamResult RunStream(const std::string& path, const Pipeline& pipe, const Calibration& cal,
                       const Sequence& like, const StreamOptions& so) {
  so.Check();
  StreamResult res;
  using Clock = std::chrono::steady_clock;
  auto since = [](Clock::time_point t0) {
    return std::chrono::duration<double>(Clock::now() - t0).count();
  };
  Clock::time_point t0 = Clock::now();
  // The soundtrack decodes on its own thread while the frames' timestamps are scanned.
  media::AudioStreamInfo ai;
  std::future<media::AudioBuffer> pending = std::async(
      std::launch::async, [&] { return ReadSoundtrack(path, so.load.audio_rate_hz, &ai); });
  media::VideoReader reader(path);
  const std::vector<media::FrameTimestamp>& stamps = reader.Timestamps();
  const media::AudioBuffer audio = pending.get();
  res.damage.Add(ai.damage);
  res.frames = static_cast<int64_t>(stamps.size());
  res.duration_s = audio.duration_s();
  res.source_size = cv::Size(reader.info().width, reader.info().height);
  res.analysis_size =
      media::FitWithin(res.source_size.width, res.source_size.height, so.load.max_size_px);
  media::VideoReaderOptions vo;
  vo.scale_in_yuv = true;
  if (res.analysis_size != res.source_size) {
    vo.width = res.analysis_size.width;
    vo.height = res.analysis_size.height;
  }
  reader.SetOutput(vo);

  Sequence base = like;
  base.source_size = res.source_size;
  const double scale = static_cast<double>(res.analysis_size.width) / res.source_size.width;
  base.focal_px = like.focal_px * scale;
  if (like.principal_px) base.principal_px = *like.principal_px * scale;

  res.read_s = since(t0);
  t0 = Clock::now();
  const OnsetDetector onsets(pipe.options().onset);
  const std::vector<AudioCandidate> candidates =
      onsets.Candidates(audio.samples, audio.sample_rate_hz, audio.t0_s);
  res.windows = PlanStreamWindows(candidates, pipe.options(), cal, base, so);
  res.scan_s = since(t0);

  Progress progress("avd-eval: windows", static_cast<int64_t>(res.windows.size()));
  double last_pts_s = -1e300;  // of the last frame read
  FramePool pool(res.analysis_size, CV_8UC3);
  for (const StreamWindow& w : res.windows) {
    t0 = Clock::now();
    const Sequence seq =
        WindowSequence(&reader, &pool, audio, base, w, so, &res.frames_decoded, &last_pts_s);
    res.decode_s += since(t0);
    progress.Advance();
    if (seq.frames.size() < 2) continue;
    // The window's first frame in the recording: its PTS in the timestamp table.
    const auto first =
        std::lower_bound(stamps.begin(), stamps.end(), seq.pts_s.front() - 1e-7,
                         [](const media::FrameTimestamp& t, double s) { return t.pts_s < s; });
    t0 = Clock::now();
    Gather(pipe.Run(seq, cal), w, first - stamps.begin(), &res.result);
    res.pipeline_s += since(t0);
  }
  progress.Finish();
  res.damage.Add(reader.damage());
  std::sort(res.result.events.begin(), res.result.events.end(),
            [](const Event& a, const Event& b) { return a.t_audio_s < b.t_audio_s; });
  return res;
}

}  // namespace avd::pipeline
