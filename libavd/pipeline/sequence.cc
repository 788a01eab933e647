#include "libavd/pipeline/sequence.h"

#include <sys/mman.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <future>

#include "libavd/core/error.h"
#include "libavd/media/audio_reader.h"
#include "libavd/media/video_reader.h"

namespace avd::pipeline {

Sequence Sequence::Subsampled(int n, int phase) const {
  Sequence s = *this;
  s.frames.clear();
  s.pts_s.clear();
  for (size_t i = static_cast<size_t>(phase); i < frames.size(); i += static_cast<size_t>(n)) {
    s.frames.push_back(frames[i]);
    s.pts_s.push_back(pts_s[i]);
  }
  return s;
}

double MeanFrameInterval(const std::vector<double>& pts_s) {
  // The mean step: at 240 fps in 1/600 ticks steps alternate 3.33 and 5.00 ms, so a median
  // would say 200 fps.
  if (pts_s.size() < 2) return 0.0;
  return (pts_s.back() - pts_s.front()) / static_cast<double>(pts_s.size() - 1);
}

double Sequence::FrameInterval() const { return MeanFrameInterval(pts_s); }

int SubsampleStep(const std::vector<double>& pts_s, double fps) {
  const double step_s = MeanFrameInterval(pts_s);
  if (step_s <= 0 || fps <= 0) return 1;
  return std::max(1, static_cast<int>(std::lround(1.0 / (step_s * fps))));
}

void CheckSubsampleRate(const std::vector<double>& pts_s, double fps, const std::string& what) {
  const double step_s = MeanFrameInterval(pts_s);
  if (step_s <= 0) return;
  const double base = 1.0 / step_s;
  const double n = base / fps;
  const double whole = std::max(1.0, std::round(n));
  if (std::isfinite(fps) && fps > 0 && fps <= base * 1.005 && std::abs(n - whole) <= 0.005 * whole)
    return;
  std::string rates;
  for (int k = 1; k <= 8; ++k) rates += StrCat(k > 1 ? ", " : "", std::round(base / k * 10) / 10);
  throw Error("pipeline",
              StrCat("--fps ", fps, ": ", what, " run at ", std::round(base * 100) / 100,
                     " fps, and every n-th frame gives ", rates, ", ... fps only"),
              ErrorKind::kUsage);
}

namespace {
// The frames a clip keeps for its whole analysis, from slabs of kSlabFrames each: one allocation
// per slab instead of one per frame, and the slabs asked for transparent huge pages (Linux, THP
// in "madvise" mode, Debian's default). First touching 480 frames of 480x270 BGR (187 MB) in
// 4 KiB pages took 0.12 s of a 0.8 s `avd-eval clip` here, in 2 MiB pages 0.03 s (median of 5).
class FrameArena {
 public:
  FrameArena(cv::Size size, int type) : size_(size), type_(type) {}
  // The next frame's slot: a view of the current slab (whole rows, so continuous).
  cv::Mat Next() {
    if (slab_.empty() || used_ == kSlabFrames) {
      slab_ = cv::Mat(size_.height * kSlabFrames, size_.width, type_);
      AdviseHugePages(slab_);
      used_ = 0;
    }
    const int row = used_++ * size_.height;
    return slab_.rowRange(row, row + size_.height);
  }

 private:
  static constexpr int kSlabFrames = 32;
  static void AdviseHugePages(const cv::Mat& m) {
#ifdef MADV_HUGEPAGE
    constexpr uintptr_t kHuge = uintptr_t{2} << 20;
    const auto begin = reinterpret_cast<uintptr_t>(m.data);
    const uintptr_t end = begin + m.total() * m.elemSize();
    const uintptr_t a = (begin + kHuge - 1) & ~(kHuge - 1);
    const uintptr_t b = end & ~(kHuge - 1);
    // Only advice: where the kernel has no huge pages (or THP is off) nothing changes.
    if (b > a) madvise(m.data + (a - begin), b - a, MADV_HUGEPAGE);
#else
    (void)m;
#endif
  }
  cv::Size size_;
  int type_;
  cv::Mat slab_;
  int used_ = 0;
};

// The frames of `path` at the analysis size into `s` (frames, PTS, source size, video damage).
void ReadFrames(const std::string& path, const ClipLoadOptions& o, Sequence* s) {
  media::VideoReader reader(path);
  const auto& info = reader.info();
  s->source_size = cv::Size(info.width, info.height);
  media::VideoReaderOptions vo;
  vo.scale_in_yuv = true;
  const cv::Size size = media::FitWithin(info.width, info.height, o.max_size_px);
  if (size != s->source_size) {
    vo.width = size.width;
    vo.height = size.height;
  }
  reader.SetOutput(vo);
  FrameArena arena(size, CV_8UC3);
  media::VideoFrame f;
  while (reader.Read(&f, arena.Next())) {
    s->frames.push_back(f.image);
    s->pts_s.push_back(f.pts_s);
  }
  s->damage = reader.damage();
}
}  // namespace

Sequence LoadClip(const std::string& path, const ClipLoadOptions& o) {
  Sequence s;
  s.id = path;
  // The soundtrack decodes on its own thread while the frames do (it opens the file itself).
  media::AudioStreamInfo ai;
  std::future<media::AudioBuffer> audio = std::async(std::launch::async, [&path, &o, &ai] {
    media::AudioReaderOptions ao;
    ao.mono = true;
    ao.sample_rate_hz = o.audio_rate_hz;
    return media::ReadAudio(path, ao, &ai);
  });
  // Should the frames throw, the future's destructor waits for the thread (std::async's
  // contract) before `ai` goes.
  ReadFrames(path, o, &s);
  const media::AudioBuffer a = audio.get();
  s.damage.Add(ai.damage);
  s.audio = a.samples;
  s.audio_rate = a.sample_rate_hz;
  s.audio_t0_s = a.t0_s;
  return s;
}

}  // namespace avd::pipeline
