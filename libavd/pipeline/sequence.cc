#include "libavd/pipeline/sequence.h"

#include <algorithm>
#include <cmath>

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

Sequence LoadClip(const std::string& path, const ClipLoadOptions& o) {
  Sequence s;
  s.id = path;
  media::VideoReader reader(path);
  const auto& info = reader.info();
  s.source_size = cv::Size(info.width, info.height);
  media::VideoReaderOptions vo;
  const int big = std::max(info.width, info.height);
  if (o.max_size_px > 0 && big > o.max_size_px) {
    const double k = static_cast<double>(o.max_size_px) / big;
    vo.width = std::max(2, static_cast<int>(info.width * k) & ~1);
    vo.height = std::max(2, static_cast<int>(info.height * k) & ~1);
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
  const media::AudioBuffer a = media::ReadAudio(path, ao);
  s.audio = a.samples;
  s.audio_rate = a.sample_rate_hz;
  s.audio_t0_s = a.t0_s;
  return s;
}

}  // namespace avd::pipeline
