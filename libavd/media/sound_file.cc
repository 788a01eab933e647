#include "libavd/media/sound_file.h"

#include <sndfile.h>

#include <memory>

#include "libavd/core/error.h"
#include "libavd/core/paths.h"

namespace avd::media {
namespace {
constexpr const char* kComponent = "media.sndfile";

struct SndCloser {
  void operator()(SNDFILE* f) const { sf_close(f); }
};
using SndPtr = std::unique_ptr<SNDFILE, SndCloser>;

int FormatCode(SoundFormat f) {
  switch (f) {
    case SoundFormat::kWavPcm16:
      return SF_FORMAT_WAV | SF_FORMAT_PCM_16;
    case SoundFormat::kWavPcm24:
      return SF_FORMAT_WAV | SF_FORMAT_PCM_24;
    case SoundFormat::kWavFloat:
      return SF_FORMAT_WAV | SF_FORMAT_FLOAT;
    case SoundFormat::kFlac16:
      return SF_FORMAT_FLAC | SF_FORMAT_PCM_16;
    case SoundFormat::kFlac24:
      return SF_FORMAT_FLAC | SF_FORMAT_PCM_24;
  }
  return 0;
}
}  // namespace

AudioBuffer ReadSoundFile(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec))
    throw Error(kComponent, StrCat(path.string(), ": no such file"));
  if (std::filesystem::file_size(path, ec) == 0) {
    throw Error(kComponent, StrCat(path.string(), ": file is empty (0 bytes)"));
  }
  SF_INFO info{};
  SndPtr file(sf_open(path.c_str(), SFM_READ, &info));
  if (!file) throw Error(kComponent, StrCat(path.string(), ": ", sf_strerror(nullptr)));
  AudioBuffer out;
  out.sample_rate_hz = info.samplerate;
  out.channels = info.channels;
  out.t0_s = 0.0;
  out.samples.resize(static_cast<size_t>(info.frames) * info.channels);
  const sf_count_t got = sf_readf_float(file.get(), out.samples.data(), info.frames);
  if (got != info.frames) {
    throw Error(kComponent, StrCat(path.string(), ": truncated: read ", got, " of ", info.frames,
                                   " frames (", sf_strerror(file.get()), ")"));
  }
  return out;
}

void WriteSoundFile(const std::filesystem::path& path, const AudioBuffer& audio,
                    SoundFormat format) {
  if (audio.channels <= 0 || audio.sample_rate_hz <= 0) {
    throw Error(kComponent, StrCat(path.string(), ": audio has no channels or rate"),
                ErrorKind::kUsage);
  }
  AtomicFile out(path);
  SF_INFO info{};
  info.samplerate = audio.sample_rate_hz;
  info.channels = audio.channels;
  info.format = FormatCode(format);
  {
    SndPtr file(sf_open(out.temp_path().c_str(), SFM_WRITE, &info));
    if (!file)
      throw Error(kComponent, StrCat(path.string(), ": cannot create: ", sf_strerror(nullptr)));
    // Clip instead of wrapping around when a float sample exceeds full scale.
    sf_command(file.get(), SFC_SET_CLIPPING, nullptr, SF_TRUE);
    const sf_count_t n = audio.frames();
    if (sf_writef_float(file.get(), audio.samples.data(), n) != n) {
      throw Error(kComponent, StrCat(path.string(), ": write failed: ", sf_strerror(file.get())));
    }
  }
  out.Commit();
}

}  // namespace avd::media
