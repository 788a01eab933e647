#include "libavd/pipeline/sequence.h"

#include <algorithm>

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

double Sequence::FrameInterval() const {
  if (pts_s.size() < 2) return 0.0;
  std::vector<double> d;
  for (size_t i = 1; i < pts_s.size(); ++i) d.push_back(pts_s[i] - pts_s[i - 1]);
  std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2), d.end());
  return d[d.size() / 2];
}

Sequence LoadClip(const std::string& path, const ClipLoadOptions& o) {
  Sequence s;
  s.id = path;
  media::VideoReader reader(path);
  const auto& info = reader.info();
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
