#include "libavd/media/sound_file.h"

#include <gtest/gtest.h>

#include <cmath>

#include "libavd/core/error.h"
#include "libavd/media/audio_reader.h"
#include "support/test_support.h"

namespace avd::media {
namespace {

struct FormatCase {
  const char* name;
  SoundFormat format;
  const char* ext;
  double tolerance;  // of one sample's value
};
void PrintTo(const FormatCase& c, std::ostream* os) { *os << c.name; }

class SoundFileRoundTrip : public ::testing::TestWithParam<FormatCase> {};

TEST_P(SoundFileRoundTrip, SamplesComeBack) {
  const FormatCase& c = GetParam();
  test::TempDir dir;
  AudioBuffer a;
  a.sample_rate_hz = 48000;
  a.channels = 2;
  for (int i = 0; i < 4800; ++i) {
    a.samples.push_back(static_cast<float>(0.6 * std::sin(i * 0.05)));
    a.samples.push_back(static_cast<float>(-0.3 * std::cos(i * 0.011)));
  }
  const auto path = dir / (std::string("x.") + c.ext);
  WriteSoundFile(path, a, c.format);
  const AudioBuffer b = ReadSoundFile(path);
  ASSERT_EQ(b.sample_rate_hz, 48000);
  ASSERT_EQ(b.channels, 2);
  ASSERT_EQ(b.samples.size(), a.samples.size());
  double worst = 0.0;
  for (size_t i = 0; i < a.samples.size(); ++i)
    worst = std::max(worst, std::abs(static_cast<double>(a.samples[i] - b.samples[i])));
  EXPECT_LE(worst, c.tolerance);
  // FFmpeg reads the same file to the same samples.
  const AudioBuffer viaff = ReadAudio(path.string());
  ASSERT_EQ(viaff.samples.size(), b.samples.size());
  EXPECT_EQ(viaff.t0_s, 0.0);
  for (size_t i = 0; i < b.samples.size(); i += 97)
    EXPECT_NEAR(viaff.samples[i], b.samples[i], 1e-6);
}

INSTANTIATE_TEST_SUITE_P(
    Formats, SoundFileRoundTrip,
    ::testing::Values(FormatCase{"wav16", SoundFormat::kWavPcm16, "wav", 1.0 / 32768},
                      FormatCase{"wav24", SoundFormat::kWavPcm24, "wav", 1.0 / 8388608},
                      FormatCase{"wavfloat", SoundFormat::kWavFloat, "wav", 0.0},
                      FormatCase{"flac16", SoundFormat::kFlac16, "flac", 1.0 / 32768},
                      FormatCase{"flac24", SoundFormat::kFlac24, "flac", 1.0 / 8388608}),
    [](const auto& p) { return std::string(p.param.name); });

TEST(SoundFile, RealImpactRecording) {
  const AudioBuffer a = ReadSoundFile(test::DataPath("perc_impact1.flac"));
  EXPECT_EQ(a.sample_rate_hz, 44100);
  EXPECT_GT(a.frames(), 1000);
  float peak = 0;
  for (float v : a.samples) peak = std::max(peak, std::abs(v));
  EXPECT_GT(peak, 0.1f);
}

TEST(SoundFile, BadFilesNameTheFile) {
  test::TempDir dir;
  EXPECT_THROW(ReadSoundFile(dir / "missing.wav"), Error);
  {
    std::FILE* f = std::fopen((dir / "junk.wav").c_str(), "wb");
    std::fputs("RIFF but not really", f);
    std::fclose(f);
  }
  try {
    ReadSoundFile(dir / "junk.wav");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("junk.wav"), std::string::npos);
    EXPECT_EQ(e.component(), "media.sndfile");
  }
}

}  // namespace
}  // namespace avd::media
