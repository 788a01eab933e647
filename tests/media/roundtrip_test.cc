// Acceptance 2 of the foundation: what the writer puts in a MOV reads back at the same times.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "libavd/core/error.h"
#include "libavd/media/audio_reader.h"
#include "libavd/media/clip_writer.h"
#include "libavd/media/video_reader.h"
#include "support/test_support.h"

namespace avd::media {
namespace {

using test::TempDir;

constexpr int kW = 160;
constexpr int kH = 96;
constexpr int64_t kFlashFrame = 37;

struct Case {
  const char* name;
  AudioCodec audio;
  int rate_hz;
  int max_b_frames;
  double click_tolerance_samples;
};
void PrintTo(const Case& c, std::ostream* os) { *os << c.name; }

// 240 fps as an iPhone writes it at time base 1/600: ticks 0, 3, 5, 8, 10, ... (2/3 alternate).
int64_t IphoneTicks(int64_t i) { return (5 * i + 1) / 2; }

void WriteClip(const std::filesystem::path& path, const Case& c, int64_t frames, double t_click_s,
               std::vector<int64_t>* ticks_out) {
  ClipWriterOptions o;
  o.width = kW;
  o.height = kH;
  o.max_b_frames = c.max_b_frames;
  o.audio_codec = c.audio;
  o.sample_rate_hz = c.rate_hz;
  ClipWriter w(path, o);
  for (int64_t i = 0; i < frames; ++i) {
    const int64_t t = IphoneTicks(i);
    w.WriteVideoFrameTicks(test::PatternFrame(kW, kH, i, kFlashFrame), t);
    ticks_out->push_back(t);
  }
  const auto n = static_cast<int64_t>(std::llround(frames / 240.0 * c.rate_hz));
  w.WriteAudio(test::ClickTrack(c.rate_hz, n, 0.0, t_click_s));
  w.Finish();
}

int64_t BrightestFrame(const std::vector<VideoFrame>& frames) {
  int64_t best = -1;
  double best_v = -1;
  for (const VideoFrame& f : frames) {
    const double v = cv::mean(f.image)[0];
    if (v > best_v) {
      best_v = v;
      best = f.index;
    }
  }
  return best;
}

class RoundTrip : public ::testing::TestWithParam<Case> {};

TEST_P(RoundTrip, FramePtsFlashAndClickComeBackWhereWritten) {
  const Case& c = GetParam();
  TempDir dir;
  const auto path = dir / "clip.mov";
  const double t_click_s = 0.2718281;  // between samples at 44.1 and 48 kHz
  std::vector<int64_t> ticks;
  WriteClip(path, c, 96, t_click_s, &ticks);

  VideoReader reader(path.string());
  EXPECT_EQ(reader.info().time_base.den % 600, 0) << reader.info().time_base.str();
  std::vector<VideoFrame> frames;
  VideoFrame f;
  while (reader.Read(&f)) frames.push_back(f);
  ASSERT_EQ(frames.size(), ticks.size());
  for (size_t i = 0; i < frames.size(); ++i) {
    EXPECT_NEAR(frames[i].pts_s, ticks[i] / 600.0, 1e-6) << "frame " << i;
    EXPECT_EQ(frames[i].index, static_cast<int64_t>(i));
  }
  EXPECT_EQ(BrightestFrame(frames), kFlashFrame);
  EXPECT_NEAR(frames[kFlashFrame].pts_s, IphoneTicks(kFlashFrame) / 600.0, 1e-6);

  // The timestamp table (no decode) agrees with the decoder frame by frame.
  const auto& table = reader.Timestamps();
  ASSERT_EQ(table.size(), frames.size());
  for (size_t i = 0; i < table.size(); ++i) {
    EXPECT_EQ(table[i].pts, frames[i].pts) << "frame " << i;
    EXPECT_EQ(table[i].key, frames[i].key) << "frame " << i;
  }

  AudioStreamInfo info;
  const AudioBuffer audio = ReadAudio(path.string(), {}, &info);
  EXPECT_EQ(audio.sample_rate_hz, c.rate_hz);
  EXPECT_NEAR(audio.t0_s, 0.0, 0.5 / c.rate_hz);
  if (c.audio == AudioCodec::kAac) {
    EXPECT_EQ(info.skip_start_samples, 1024) << "FFmpeg AAC priming";
  }
  const auto ref = test::ClickTrack(c.rate_hz, audio.frames(), audio.t0_s, t_click_s);
  const double lag = test::BestLag(audio.samples, ref, 200);
  RecordProperty("click_lag_samples", std::to_string(lag));
  EXPECT_NEAR(lag, 0.0, c.click_tolerance_samples);

  // Resampled to 48 kHz: the click stays put to a sample at the new rate.
  if (c.rate_hz != 48000) {
    AudioReaderOptions ro;
    ro.sample_rate_hz = 48000;
    const AudioBuffer a48 = ReadAudio(path.string(), ro);
    EXPECT_EQ(a48.sample_rate_hz, 48000);
    EXPECT_NEAR(static_cast<double>(a48.frames()), audio.frames() * 48000.0 / c.rate_hz, 1.0);
    const auto ref48 = test::ClickTrack(48000, a48.frames(), a48.t0_s, t_click_s);
    const double lag48 = test::BestLag(a48.samples, ref48, 200);
    RecordProperty("click_lag_samples_at_48k", std::to_string(lag48));
    EXPECT_NEAR(lag48, 0.0, 0.25) << "after resampling to 48 kHz (contract: +-1 sample)";
  }
}

INSTANTIATE_TEST_SUITE_P(
    Codecs, RoundTrip,
    // The contract is +-1 sample (PCM) and +-2 (AAC); measured lags are below 0.002 samples, so
    // the tests hold a tighter line to catch regressions early.
    ::testing::Values(Case{"pcm48", AudioCodec::kPcm16, 48000, 0, 0.05},
                      Case{"pcm44", AudioCodec::kPcm16, 44100, 0, 0.05},
                      Case{"aac48", AudioCodec::kAac, 48000, 0, 0.25},
                      Case{"aac44", AudioCodec::kAac, 44100, 0, 0.25},
                      Case{"aac48_bframes", AudioCodec::kAac, 48000, 3, 0.25},
                      Case{"float48_bframes", AudioCodec::kPcmFloat, 48000, 3, 0.05}),
    [](const auto& p) { return std::string(p.param.name); });

TEST(RoundTripVfr, IrregularFrameTimesAndFineTimeBaseSurvive) {
  TempDir dir;
  const auto path = dir / "vfr.mp4";
  ClipWriterOptions o;
  o.width = kW;
  o.height = kH;
  o.video_time_base = {1, 90000};
  o.max_b_frames = 2;
  ClipWriter w(path, o);
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> jitter(-40, 40);
  std::vector<double> written;
  double t = 0.0125;  // the stream does not start at 0
  for (int i = 0; i < 60; ++i) {
    written.push_back(w.WriteVideoFrame(test::PatternFrame(kW, kH, i, 11), t));
    // 240 fps with jitter, and one dropped frame after frame 30.
    t += (375 + jitter(rng)) / 90000.0 + (i == 30 ? 1 / 240.0 : 0.0);
  }
  w.Finish();
  VideoReader reader(path.string());
  VideoFrame f;
  size_t n = 0;
  while (reader.Read(&f)) {
    ASSERT_LT(n, written.size());
    EXPECT_NEAR(f.pts_s, written[n], 1e-6) << "frame " << n;
    ++n;
  }
  EXPECT_EQ(n, written.size());
  EXPECT_NEAR(reader.info().start_s, written.front(), 1e-6);
}

TEST(RoundTripPcm, DelayedAudioTrackStartsWhereAsked) {
  TempDir dir;
  const auto path = dir / "late.mov";
  ClipWriterOptions o;
  o.width = kW;
  o.height = kH;
  o.audio_codec = AudioCodec::kPcm24;
  o.audio_t0_s = 0.0371;  // 1780.8 samples: rounded to the sample grid
  ClipWriter w(path, o);
  for (int i = 0; i < 24; ++i)
    w.WriteVideoFrameTicks(test::PatternFrame(kW, kH, i, -1), IphoneTicks(i));
  const double t0 = 1781.0 / 48000.0;
  w.WriteAudio(test::ClickTrack(48000, 4800, t0, 0.06));
  w.Finish();
  const AudioBuffer a = ReadAudio(path.string());
  EXPECT_NEAR(a.t0_s, t0, 1.0 / 48000);
  const auto ref = test::ClickTrack(48000, a.frames(), a.t0_s, 0.06);
  EXPECT_NEAR(test::BestLag(a.samples, ref, 100), 0.0, 1.0);
}

TEST(ClipWriterOptions, RejectsWhatAMovCannotHold) {
  ClipWriterOptions o;
  o.width = 161;
  o.height = 96;
  EXPECT_THROW(o.Check(), Error);
  o.width = 160;
  o.audio_codec = AudioCodec::kAac;
  o.audio_t0_s = 0.01;
  EXPECT_THROW(o.Check(), Error);
  o.audio_t0_s = 0.0;
  EXPECT_NO_THROW(o.Check());
}

TEST(ClipWriter, UnfinishedWriteLeavesThePreviousFileIntact) {
  TempDir dir;
  const auto path = dir / "keep.mov";
  ClipWriterOptions o;
  o.width = kW;
  o.height = kH;
  {
    ClipWriter w(path, o);
    for (int i = 0; i < 5; ++i) w.WriteVideoFrameTicks(test::PatternFrame(kW, kH, i, -1), i * 3);
    w.Finish();
  }
  const auto size = std::filesystem::file_size(path);
  {
    ClipWriter w(path, o);
    for (int i = 0; i < 50; ++i) w.WriteVideoFrameTicks(test::PatternFrame(kW, kH, i, -1), i * 3);
    // destroyed without Finish(): as if the run was interrupted
  }
  EXPECT_EQ(std::filesystem::file_size(path), size);
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path())) {
    (void)e;
    ++files;
  }
  EXPECT_EQ(files, 1) << "no temporary file is left behind";
}

TEST(ClipWriter, RejectsNonIncreasingPts) {
  TempDir dir;
  ClipWriterOptions o;
  o.width = kW;
  o.height = kH;
  ClipWriter w(dir / "x.mov", o);
  w.WriteVideoFrameTicks(test::PatternFrame(kW, kH, 0, -1), 10);
  try {
    w.WriteVideoFrameTicks(test::PatternFrame(kW, kH, 1, -1), 10);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("does not increase"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace avd::media
