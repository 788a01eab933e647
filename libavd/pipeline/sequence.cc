#include "libavd/pipeline/sequence.h"

#include <algorithm>
#include <cmath>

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

Sequence LoadClip(const std::string& path, const ClipLoadOptions& o) {
  Sequence s;
  s.id = path;
  media::VideoReader reader(path);
  const auto& info = reader.info();
  s.source_size = cv::Size(info.width, info.height);
  media::VideoReaderOptions vo;
  vo.scale_in_yuv = true;
  const cv::Size size = media::FitWithin(info.width, info.height, o.max_size_px);
  if (size != s.source_size) {
    vo.width = size.width;
    vo.height = size.height;
  }
  reader.SetOutput(vo);
  media::VideoFrame f;
  while (reader.Read(&f)) {
    s.frames.push_back(f.image);
    s.pts_s.push_back(f.pts_s);
  }
  media::AudioReaderOptions ao;
  ao.mono = true;
  ao.sample_rate_hz = o.audio_rate_hz;
  media::AudioStreamInfo ai;
  const media::AudioBuffer a = media::ReadAudio(path, ao, &ai);
  s.damage = reader.damage();
  s.damage.Add(ai.damage);
  s.audio = a.samples;
  s.audio_rate = a.sample_rate_hz;
  s.audio_t0_s = a.t0_s;
  return s;
}

}  // namespace avd::pipeline
