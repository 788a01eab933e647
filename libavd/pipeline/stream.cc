#include "libavd/pipeline/stream.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <future>
#include <memory>
#include <optional>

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
  const bool ok = before_s >= 0 && after_s >= 0 && calibrated_margin_s >= 0 && seek_gain_s >= 0 &&
                  scan_block_s > 0 && scan_context_s >= 0 && max_window_s > before_s + after_s &&
                  audio_lead_s >= 0 && audio_tail_s >= 0;
  if (!ok) {
    throw Error(kComponent,
                "before_s, after_s, margins, audio spans and scan_context_s must be >= 0, "
                "scan_block_s > 0, max_window_s longer than before_s + after_s",
                ErrorKind::kUsage);
  }
}

StreamWindowPlanner::StreamWindowPlanner(const PipelineOptions& po, const Calibration& cal,
                                         const Sequence& like, const StreamOptions& so)
    : po_(po),
      cal_(cal),
      like_(like),
      so_(so),
      // Sound lags light by range (1/v - 1/c) (paper §III) plus the device offset.
      lag_max_s_(po.max_range_m *
                 (1.0 / SpeedOfSound(like.temperature_c) - 1.0 / kSpeedOfLight_m_s)) {}

void StreamWindowPlanner::Span(double t_s, double* from, double* to) const {
  double off_lo = po_.uncalibrated_t_hw_min_s, off_hi = po_.uncalibrated_t_hw_max_s;
  if (cal_.calibrated) {
    const double off = cal_.OffsetAt(like_.device, like_.material, t_s);
    off_lo = off - so_.calibrated_margin_s;
    off_hi = off + so_.calibrated_margin_s;
  }
  *from = t_s - off_hi - lag_max_s_ - so_.before_s;
  *to = t_s - off_lo + so_.after_s;
}

double StreamWindowPlanner::AudioFromFor(double t_s) const {
  double from = 0, to = 0;
  Span(t_s, &from, &to);
  return from - so_.audio_lead_s;
}

void StreamWindowPlanner::Add(const AudioCandidate& c) {
  double from = 0, to = 0;
  Span(c.t_s, &from, &to);
  if (open_ && from <= current_.video_to_s && to - current_.video_from_s <= so_.max_window_s) {
    current_.video_to_s = std::max(current_.video_to_s, to);
    current_.audio_to_s = current_.video_to_s + so_.audio_tail_s;
    current_.last_candidate_s = c.t_s;
    ++current_.candidates;
    return;
  }
  if (open_) Close(0.5 * (current_.last_candidate_s + c.t_s));
  current_ = {from, to,   from - so_.audio_lead_s, to + so_.audio_tail_s, next_owns_from_s_, 0,
              1,    c.t_s};
  open_ = true;
}

void StreamWindowPlanner::Close(double owns_to_s) {
  current_.owns_to_s = std::min(owns_to_s, current_.audio_to_s);
  next_owns_from_s_ = current_.owns_to_s;
  closed_.push_back(current_);
  open_ = false;
}

void StreamWindowPlanner::ScannedTo(double t_s) {
  // No candidate from here on can join the open window, and the boundary with the next one,
  // midway to it, would lie past this window's audio: its audio end is the boundary.
  if (open_ && t_s >= 2 * current_.audio_to_s - current_.last_candidate_s)
    Close(current_.audio_to_s);
}

void StreamWindowPlanner::Finish() {
  if (open_) Close(1e300);
}

std::vector<StreamWindow> StreamWindowPlanner::TakeClosed() {
  std::vector<StreamWindow> out;
  out.swap(closed_);
  return out;
}

double StreamWindowPlanner::EarliestAudioNeeded() const {
  double t = open_ ? current_.audio_from_s : 1e300;
  for (const StreamWindow& w : closed_) t = std::min(t, w.audio_from_s);
  return t;
}

std::vector<StreamWindow> PlanStreamWindows(const std::vector<AudioCandidate>& candidates,
                                            const PipelineOptions& po, const Calibration& cal,
                                            const Sequence& like, const StreamOptions& so) {
  StreamWindowPlanner planner(po, cal, like, so);
  for (const AudioCandidate& c : candidates) planner.Add(c);
  planner.Finish();
  return planner.TakeClosed();
}

namespace {

// The soundtrack as it is decoded: the samples from some time on (mono, native rate), topped
// up a block at a time and dropped from the front once no window needs them.
class Soundtrack {
 public:
  explicit Soundtrack(const std::string& path) : reader_(path) {}
  // One more block; false at the end of the track.
  bool More(double block_s) {
    media::AudioBuffer b;
    const int rate = reader_.info().sample_rate_hz;
    if (!reader_.Next(static_cast<int64_t>(block_s * rate), &b)) {
      ended_ = true;
      return false;
    }
    if (held_.samples.empty()) {
      held_ = std::move(b);
    } else {
      held_.samples.insert(held_.samples.end(), b.samples.begin(), b.samples.end());
    }
    max_frames_ = std::max(max_frames_, held_.frames());
    return true;
  }
  void DropBefore(double t_s) {
    if (held_.samples.empty()) return;
    const auto n =
        static_cast<int64_t>(std::clamp(std::floor((t_s - held_.t0_s) * held_.sample_rate_hz), 0.0,
                                        static_cast<double>(held_.frames())));
    held_.samples.erase(held_.samples.begin(), held_.samples.begin() + n);
    held_.t0_s += static_cast<double>(n) / held_.sample_rate_hz;
  }
  // [from_s, to_s] of what is held, resampled to rate_hz where the track has another rate.
  media::AudioBuffer Slice(double from_s, double to_s, int rate_hz) const {
    media::AudioBuffer s;
    s.channels = 1;
    s.sample_rate_hz = held_.sample_rate_hz;
    const double rate = held_.sample_rate_hz;
    const auto n = held_.frames();
    // Clamped as doubles: the first scan asks from -1e300.
    const auto i0 = static_cast<int64_t>(
        std::clamp(std::floor((from_s - held_.t0_s) * rate), 0.0, static_cast<double>(n)));
    const auto i1 = static_cast<int64_t>(std::clamp(
        std::ceil((to_s - held_.t0_s) * rate), static_cast<double>(i0), static_cast<double>(n)));
    s.samples.assign(held_.samples.begin() + i0, held_.samples.begin() + i1);
    s.t0_s = held_.t0_s + static_cast<double>(i0) / rate;
    if (rate_hz > 0 && rate_hz != s.sample_rate_hz && !s.samples.empty())
      s = media::Resample(s, rate_hz);
    return s;
  }
  const media::AudioBuffer& held() const { return held_; }
  double end_s() const { return held_.t0_s + held_.duration_s(); }
  bool ended() const { return ended_; }
  int64_t max_frames() const { return max_frames_; }
  const media::AudioStreamInfo& info() const { return reader_.info(); }

 private:
  media::AudioBlockReader reader_;
  media::AudioBuffer held_;
  bool ended_ = false;
  int64_t max_frames_ = 0;
};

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

// One window as a Sequence: what `like` carries besides frames and audio (it holds none), and
// its slice of the soundtrack.
Sequence WindowShell(const Soundtrack& sound, const Sequence& like, const StreamWindow& w,
                     const StreamOptions& so) {
  Sequence s = like;
  media::AudioBuffer a = sound.Slice(w.audio_from_s, w.audio_to_s, so.load.audio_rate_hz);
  s.audio = std::move(a.samples);
  s.audio_rate = a.sample_rate_hz;
  s.audio_t0_s = a.t0_s;
  return s;
}

// The window's frames into `s` (in the pool's slots) and their PTS: by seeking when a keyframe
// lies between the last frame read and the window (StreamOptions::seek_gain_s), else decoding
// on to it.
void DecodeWindowFrames(media::VideoReader* reader, FramePool* pool,
                        const std::vector<media::FrameTimestamp>& stamps, const StreamWindow& w,
                        const StreamOptions& so, Sequence* s, int64_t* decoded,
                        double* last_pts_s) {
  double key_s = -1e300;  // the last keyframe at or before the window's start
  for (auto it =
           std::upper_bound(stamps.begin(), stamps.end(), w.video_from_s,
                            [](double t, const media::FrameTimestamp&f) { return t < f.pts_s; });
       it != stamps.begin();) {
    --it;
    if (it->key) {
      key_s = it->pts_s;
      break;
    }
  }
  if (*last_pts_s < w.video_from_s && key_s <= *last_pts_s + so.seek_gain_s)
    reader->SkipTo(w.video_from_s);
  else
    reader->Seek(w.video_from_s);
  media::VideoFrame f;
  while (reader->Read(&f, pool->Slot(s->frames.size()))) {
    ++*decoded;
    *last_pts_s = f.pts_s;
    if (f.pts_s > w.video_to_s) break;  // past the window: a later window seeks back to it
    s->frames.push_back(f.image);
    s->pts_s.push_back(f.pts_s);
  }
}

// The window's events that are its own (their sound in its share of the recording), moved onto
// the recording's frame indices; the notes prefixed with the window.
void Gather(const PipelineResult& r, const StreamWindow& w, int64_t first_frame,
            PipelineResult* out) {
  for (Event e : r.events) {
    if (e.t_audio_s < w.owns_from_s || e.t_audio_s >= w.owns_to_s) continue;
    e.frame_e += static_cast<int>(first_frame);
    e.frame_s += static_cast<int>(first_frame);
    e.mask.release();  // a frame-sized image an event: hundreds of them over a recording
    out->events.push_back(std::move(e));
  }
  out->visual_candidates += r.visual_candidates;
  out->audio_candidates += r.audio_candidates;
  for (const std::string& note : r.notes)
    out->notes.push_back(StrCat("window ", w.video_from_s, "-", w.video_to_s, " s: ", note));
}

}  // namespace

namespace {
// The soundtrack's scan for candidate onsets as its blocks arrive, each fed to the planner.
struct CandidateScan {
  CandidateScan(const PipelineOptions& po, const Calibration& cal, const Sequence& like,
                const StreamOptions& o)
      : so(o),
        onsets(po.onset),
        planner(po, cal, like, o),
        refractory_s(po.onset.refractory_ms * 1e-3) {}

  // Scans what `sound` has decoded since the last scan (with context either side).
  void Scan(const Soundtrack& sound) {
    const double until = sound.ended() ? sound.end_s() : sound.end_s() - so.scan_context_s;
    if (until <= scanned_s) return;
    const media::AudioBuffer a = sound.Slice(scanned_s - so.scan_context_s, sound.end_s(), 0);
    // A scan's candidates lie on its own grid of energy hops (22 samples at 44.1 kHz), so one
    // onset near an edge can come out a few hops apart in two scans: taken from either, within
    // the detector's refractory time of the edge, and once (not again after the last one taken).
    for (const AudioCandidate& c : onsets.Candidates(a.samples, a.sample_rate_hz, a.t0_s)) {
      if (c.t_s < scanned_s - refractory_s || c.t_s >= until) continue;
      if (c.t_s < last_candidate_s + refractory_s) continue;
      planner.Add(c);
      last_candidate_s = c.t_s;
      ++candidates;
    }
    scanned_s = until;
    planner.ScannedTo(scanned_s);
  }
  // The earliest audio still needed: by a window not closed or not taken, by a candidate still
  // to come (at or after the scan's edge), and by the next scan's context.
  double Keep() const {
    return std::min(
        planner.EarliestAudioNeeded(),
        std::min(scanned_s - so.scan_context_s, planner.AudioFromFor(scanned_s - refractory_s)));
  }

  const StreamOptions& so;
  OnsetDetector onsets;
  StreamWindowPlanner planner;
  double refractory_s;
  double scanned_s = -1e300;
  double last_candidate_s = -1e300;
  int64_t candidates = 0;
};

// Where RunStream is: the readers, the planner, the frames' slots, the result so far.
struct StreamRun {
  StreamRun(const std::string& path, const Pipeline& p, const Calibration& c, const Sequence& b,
            const StreamOptions& o)
      : pipe(p), cal(c), base(b), so(o), sound(path), video(path), scan(p.options(), c, base, o) {}
  // A decode still in flight (an error left it) finishes before what it writes goes.
  ~StreamRun() {
    if (inflight.valid()) inflight.wait();
  }
  StreamRun(const StreamRun&) = delete;
  StreamRun& operator=(const StreamRun&) = delete;

  // The closed windows whose audio is all decoded, through the pipeline: one window's frames
  // decode on a helper thread while the pipeline runs on the window before (each into its own
  // pool of slots), so decoding and analysis share the cores. `drain`: wait for all of them.
  void Pump(bool drain) {
    for (const StreamWindow& w : scan.planner.TakeClosed()) pending.push_back(w);
    while (true) {
      const bool front_ready =
          !pending.empty() && (sound.ended() || pending.front().audio_to_s <= sound.end_s());
      if (!inflight.valid() && front_ready) {
        Launch(pending.front());
        pending.erase(pending.begin());
        continue;
      }
      if (decoded) {
        RunPipeline(*decoded);
        decoded.reset();
        continue;
      }
      const bool done = inflight.valid() &&
                        inflight.wait_for(std::chrono::seconds(0)) == std::future_status::ready;
      if (inflight.valid() && (drain || front_ready || done)) {
        decoded = inflight.get();
        continue;
      }
      break;
    }
    double keep = scan.Keep();
    for (const StreamWindow& w : pending) keep = std::min(keep, w.audio_from_s);
    sound.DropBefore(keep);
  }

  struct Decoded {
    StreamWindow window;
    Sequence seq;
  };
  // Slices the window's audio here (the soundtrack is this thread's) and decodes its frames on
  // the helper thread, into the pool the window before did not use.
  void Launch(const StreamWindow& w) {
    auto shell = std::make_shared<Sequence>(WindowShell(sound, base, w, so));
    FramePool* p = pools[flip].get();
    flip ^= 1;
    inflight = std::async(std::launch::async, [this, w, shell, p] {
      using Clock = std::chrono::steady_clock;
      const Clock::time_point t0 = Clock::now();
      Decoded d{w, std::move(*shell)};
      DecodeWindowFrames(&video, p, *stamps, w, so, &d.seq, &res.frames_decoded, &last_pts_s);
      res.decode_s += std::chrono::duration<double>(Clock::now() - t0).count();
      return d;
    });
  }

  void RunPipeline(const Decoded& d);

  const Pipeline& pipe;
  const Calibration& cal;
  const Sequence& base;
  const StreamOptions& so;
  Soundtrack sound;
  media::VideoReader video;  // the helper thread's while a decode is in flight
  CandidateScan scan;
  std::vector<StreamWindow> pending;
  double last_pts_s = -1e300;  // of the last frame read
  std::unique_ptr<FramePool> pools[2];
  int flip = 0;
  std::future<Decoded> inflight;
  std::optional<Decoded> decoded;
  const std::vector<media::FrameTimestamp>* stamps = nullptr;
  StreamResult res;
};

void StreamRun::RunPipeline(const Decoded& d) {
  res.windows.push_back(d.window);
  const Sequence& seq = d.seq;
  if (seq.frames.size() < 2) return;
  // The window's first frame in the recording: its PTS in the timestamp table.
  const auto first =
      std::lower_bound(stamps->begin(), stamps->end(), seq.pts_s.front() - 1e-7,
                       [](const media::FrameTimestamp& t, double s) { return t.pts_s < s; });
  using Clock = std::chrono::steady_clock;
  const Clock::time_point t0 = Clock::now();
  Gather(pipe.Run(seq, cal), d.window, first - stamps->begin(), &res.result);
  res.pipeline_s += std::chrono::duration<double>(Clock::now() - t0).count();
}
}  // namespace

StreamResult RunStream(const std::string& path, const Pipeline& pipe, const Calibration& cal,
                       const Sequence& like, const StreamOptions& so) {
  so.Check();
  using Clock = std::chrono::steady_clock;
  const Clock::time_point start = Clock::now();
  cv::Size source;
  {  // the size only: one decoder (and its threads' frames) for the whole run is the run's own
    const media::VideoReader probe(path);
    source = cv::Size(probe.info().width, probe.info().height);
  }
  Sequence base = like;  // each window's Sequence starts as a copy: no frames or audio in it
  base.frames.clear();
  base.pts_s.clear();
  base.audio.clear();
  base.source_size = source;
  const cv::Size analysis =
      media::FitWithin(base.source_size.width, base.source_size.height, so.load.max_size_px);
  const double scale = static_cast<double>(analysis.width) / base.source_size.width;
  base.focal_px = like.focal_px * scale;
  if (like.principal_px) base.principal_px = *like.principal_px * scale;

  StreamRun run(path, pipe, cal, base, so);
  // The reader's own table (it finds each window's frame index in it too): one copy.
  const std::vector<media::FrameTimestamp>& stamps = run.video.Timestamps();
  run.stamps = &stamps;
  for (auto& p : run.pools) p = std::make_unique<FramePool>(analysis, CV_8UC3);
  run.res.frames = static_cast<int64_t>(stamps.size());
  run.res.source_size = base.source_size;
  run.res.analysis_size = analysis;
  media::VideoReaderOptions vo;
  vo.scale_in_yuv = true;
  if (analysis != base.source_size) {
    vo.width = analysis.width;
    vo.height = analysis.height;
  }
  run.video.SetOutput(vo);
  const double duration_s = stamps.empty() ? 0 : stamps.back().pts_s - stamps.front().pts_s;
  Progress progress("avd-eval: recording (s)", static_cast<int64_t>(duration_s));
  run.res.read_s = std::chrono::duration<double>(Clock::now() - start).count();
  auto since = [](Clock::time_point t) {
    return std::chrono::duration<double>(Clock::now() - t).count();
  };
  double audio_s = 0;
  while (true) {
    const Clock::time_point t0 = Clock::now();
    const bool more = run.sound.More(so.scan_block_s);
    run.scan.Scan(run.sound);
    audio_s += since(t0);
    if (!more) break;
    run.Pump(/*drain=*/false);
    progress.Set(static_cast<int64_t>(std::max(0.0, run.scan.scanned_s)));
  }
  run.scan.planner.Finish();
  run.Pump(/*drain=*/true);
  progress.Finish();
  StreamResult res = std::move(run.res);
  res.candidates = run.scan.candidates;
  res.damage.Add(run.sound.info().damage);
  res.damage.Add(run.video.damage());
  res.duration_s = run.sound.end_s();
  res.max_audio_held_s =
      static_cast<double>(run.sound.max_frames()) / std::max(1, run.sound.info().sample_rate_hz);
  res.scan_s = audio_s;
  std::sort(res.result.events.begin(), res.result.events.end(),
            [](const Event& a, const Event& b) { return a.t_audio_s < b.t_audio_s; });
  return res;
}

std::vector<StreamWindow> PlanRecordingWindows(const std::string& path, const PipelineOptions& po,
                                               const Calibration& cal, const Sequence& like,
                                               const StreamOptions& so) {
  so.Check();
  Soundtrack sound(path);
  CandidateScan scan(po, cal, like, so);
  std::vector<StreamWindow> windows;
  bool more = true;
  while (more) {
    more = sound.More(so.scan_block_s);
    scan.Scan(sound);
    if (!more) scan.planner.Finish();
    for (const StreamWindow& w : scan.planner.TakeClosed()) windows.push_back(w);
    sound.DropBefore(scan.Keep());
  }
  return windows;
}

}  // namespace avd::pipeline
