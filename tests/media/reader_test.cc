// Video/audio readers: exact random access, crop/scale, resampling, and every bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <opencv2/imgproc.hpp>
#include <random>

#include "libavd/core/error.h"
#include "libavd/media/audio_reader.h"
#include "libavd/media/clip_writer.h"
#include "libavd/media/video_reader.h"
#include "support/test_support.h"

namespace avd::media {
namespace {

using test::TempDir;
namespace fs = std::filesystem;

constexpr int kW = 128;
constexpr int kH = 80;

// 120 frames at 240 fps (1/600 ticks, 2/3 alternating), keyframe every 24 frames, B-frames.
fs::path WriteSeekClip(const TempDir& dir, const std::string& name = "seek.mov",
                       bool faststart = false) {
  ClipWriterOptions o;
  o.width = kW;
  o.height = kH;
  o.gop_size = 24;
  o.max_b_frames = 2;
  o.audio_codec = AudioCodec::kAac;
  o.faststart = faststart;
  const fs::path path = dir / name;
  ClipWriter w(path, o);
  for (int i = 0; i < 120; ++i)
    w.WriteVideoFrameTicks(test::PatternFrame(kW, kH, i, -1), (5 * i + 1) / 2);
  w.WriteAudio(test::ClickTrack(48000, 24000, 0.0, 0.25));
  w.Finish();
  return path;
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

void ExpectError(const std::function<void()>& f, const std::string& file,
                 const std::string& needle) {
  const std::string msg = ErrorOf(f);
  ASSERT_FALSE(msg.empty()) << "expected an avd::Error containing '" << needle << "'";
  EXPECT_NE(msg.find(file), std::string::npos) << msg;
  EXPECT_NE(msg.find(needle), std::string::npos) << msg;
}

double MeanAbsDiff(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat d;
  cv::absdiff(a, b, d);
  return cv::mean(d)[0];
}

TEST(VideoReader, RandomAccessGivesTheExactFrameInAnyOrder) {
  TempDir dir;
  const fs::path path = WriteSeekClip(dir);
  std::vector<VideoFrame> seq;
  {
    VideoReader r(path.string());
    VideoFrame f;
    while (r.Read(&f)) seq.push_back(f);
  }
  ASSERT_EQ(seq.size(), 120u);
  VideoReader r(path.string());
  std::vector<int> order(120);
  for (int i = 0; i < 120; ++i) order[static_cast<size_t>(i)] = i;
  std::shuffle(order.begin(), order.end(), std::mt19937(3));
  order.resize(40);
  for (int i : order) {
    VideoFrame f;
    ASSERT_TRUE(r.ReadIndex(i, &f)) << i;
    EXPECT_EQ(f.index, i);
    EXPECT_EQ(f.pts, seq[static_cast<size_t>(i)].pts);
    EXPECT_EQ(MeanAbsDiff(f.image, seq[static_cast<size_t>(i)].image), 0.0) << "frame " << i;
  }
  // By time: a time between two frames gives the next one; past the end gives nothing.
  VideoFrame f;
  ASSERT_TRUE(r.ReadAt(seq[50].pts_s - 0.0001, &f));
  EXPECT_EQ(f.index, 50);
  ASSERT_TRUE(r.Read(&f));
  EXPECT_EQ(f.index, 51) << "reading goes on after a seek";
  EXPECT_FALSE(r.ReadAt(seq.back().pts_s + 0.01, &f));
  ASSERT_TRUE(r.ReadAt(-1.0, &f));
  EXPECT_EQ(f.index, 0);
}

TEST(VideoReader, CropScaleGrayAndRotation) {
  TempDir dir;
  const fs::path path = WriteSeekClip(dir);
  VideoReaderOptions o;
  o.crop = cv::Rect(16, 8, 64, 48);
  VideoReader full(path.string());
  VideoReader cropped(path.string(), o);
  VideoFrame a, b;
  ASSERT_TRUE(full.Read(&a));
  ASSERT_TRUE(cropped.Read(&b));
  ASSERT_EQ(b.image.cols, 64);
  ASSERT_EQ(b.image.rows, 48);
  EXPECT_LT(MeanAbsDiff(a.image(o.crop), b.image), 1.5) << "the crop is the same pixels";

  o.width = 32;  // height follows the aspect ratio
  o.pixel_format = PixelFormat::kGray;
  VideoReader small(path.string(), o);
  ASSERT_TRUE(small.Read(&b));
  EXPECT_EQ(b.image.cols, 32);
  EXPECT_EQ(b.image.rows, 24);
  EXPECT_EQ(b.image.type(), CV_8UC1);

  VideoReaderOptions bad;
  bad.crop = cv::Rect(100, 0, 64, 48);
  VideoReader outside(path.string(), bad);
  ExpectError([&] { outside.Read(&b); }, "seek.mov", "lies outside");

  // The real iPhone clip is portrait: -90 degrees in its display matrix.
  VideoReaderOptions rot;
  rot.apply_rotation = true;
  VideoReader iphone(test::DataPath("with-gps.mov").string(), rot);
  EXPECT_EQ(iphone.info().rotation_deg, -90);
  ASSERT_TRUE(iphone.Read(&b));
  EXPECT_EQ(b.image.cols, 320);
  EXPECT_EQ(b.image.rows, 568);
}

TEST(AudioReader, ResampleKeepsTimeAndDownmixAverages) {
  AudioBuffer in;
  in.sample_rate_hz = 44100;
  in.channels = 2;
  in.t0_s = 0.125;
  const auto click = test::ClickTrack(44100, 44100, in.t0_s, 0.5001234);
  for (float v : click) {
    in.samples.push_back(v);
    in.samples.push_back(0.5f * v);
  }
  const AudioBuffer mono = DownmixMono(in);
  ASSERT_EQ(mono.channels, 1);
  EXPECT_FLOAT_EQ(mono.samples[22050], 0.75f * click[22050]);
  for (int rate : {48000, 16000, 96000}) {
    const AudioBuffer out = Resample(mono, rate);
    EXPECT_EQ(out.t0_s, in.t0_s);
    EXPECT_NEAR(static_cast<double>(out.frames()), 44100.0 * rate / 44100, 1.0);
    const auto ref = test::ClickTrack(rate, out.frames(), out.t0_s, 0.5001234, 0.375f);
    EXPECT_NEAR(test::BestLag(out.samples, ref, 100), 0.0, 0.25) << rate << " Hz";
  }
}

TEST(AudioReader, RealIphoneClipStartsAtZero) {
  AudioStreamInfo info;
  const AudioBuffer a = ReadAudio(test::DataPath("with-gps.mov").string(), {}, &info);
  EXPECT_EQ(info.codec, "aac");
  EXPECT_EQ(info.sample_rate_hz, 44100);
  EXPECT_EQ(info.channels, 1);
  EXPECT_EQ(a.t0_s, 0.0);
  EXPECT_GT(a.frames(), 44100 * 4);
}

// AudioBlockReader: the blocks of a long recording's soundtrack, laid end to end, are ReadAudio's
// track, sample for sample and on its clock (priming and the edit's end as ReadAudio applies).
TEST(AudioReader, BlocksAreTheWholeTrackInPieces) {
  const std::string path = test::DataPath("with-gps.mov").string();
  AudioReaderOptions mono;
  mono.mono = true;
  const AudioBuffer whole = ReadAudio(path, mono);
  for (const int64_t block : {1000, 44100, 1000000}) {
    AudioBlockReader r(path);
    AudioBuffer b;
    std::vector<float> joined;
    double t0 = -1;
    int blocks = 0;
    while (r.Next(block, &b)) {
      if (t0 < 0) t0 = b.t0_s;
      EXPECT_NEAR(b.t0_s, whole.t0_s + static_cast<double>(joined.size()) / whole.sample_rate_hz,
                  1e-9);
      EXPECT_LE(b.frames(), block);
      joined.insert(joined.end(), b.samples.begin(), b.samples.end());
      ++blocks;
    }
    EXPECT_EQ(t0, whole.t0_s);
    EXPECT_EQ(joined, whole.samples) << block << "-sample blocks";
    EXPECT_EQ(blocks, (whole.frames() + block - 1) / block);
    EXPECT_EQ(r.info().sample_rate_hz, 44100);
  }
}

class BadInput : public ::testing::Test {
 protected:
  TempDir dir;
  fs::path Write(const std::string& name, const std::string& bytes) {
    const fs::path p = dir / name;
    std::ofstream(p, std::ios::binary) << bytes;
    return p;
  }
  fs::path Truncate(const fs::path& src, const std::string& name, double fraction) {
    std::ifstream in(src, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    return Write(name, bytes.substr(0, static_cast<size_t>(bytes.size() * fraction)));
  }
};

TEST_F(BadInput, EmptyMissingDirectoryAndNonMedia) {
  const fs::path empty = Write("empty.mov", "");
  ExpectError([&] { VideoReader r(empty.string()); }, "empty.mov", "file is empty (0 bytes)");
  ExpectError([&] { ReadAudio(empty.string()); }, "empty.mov", "file is empty (0 bytes)");
  ExpectError([&] { VideoReader r((dir / "nope.mov").string()); }, "nope.mov", "no such file");
  ExpectError([&] { VideoReader r(dir.path().string()); }, dir.path().string(), "is a directory");
  const fs::path text = Write("notes.mov", "these are field notes, not a clip\n");
  ExpectError([&] { VideoReader r(text.string()); }, "notes.mov", "not a media file");
}

TEST_F(BadInput, UrlsAndProtocolsAreNeverOpened) {
  for (const std::string url : {"http://127.0.0.1:9/clip.mov", "concat:a.mov|b.mov", "pipe:0",
                                "subfile,,start,0,end,0,,:x.mov"}) {
    ExpectError([&] { VideoReader r(url); }, url, "not a local file");
  }
  // A local file whose name looks like a protocol is opened as that file.
  const fs::path src = WriteSeekClip(dir);
  const fs::path odd = dir / "concat:odd.mov";
  fs::copy_file(src, odd);
  VideoReader r(odd.string());
  VideoFrame f;
  EXPECT_TRUE(r.Read(&f));
}

TEST_F(BadInput, TruncatedClips) {
  const fs::path moov_last = WriteSeekClip(dir, "a.mov");
  const fs::path cut = Truncate(moov_last, "cut.mov", 0.6);
  ExpectError([&] { VideoReader r(cut.string()); }, "cut.mov", "truncated or incomplete MOV/MP4");
  ExpectError([&] { ReadAudio(cut.string()); }, "cut.mov", "no 'moov' box");

  const fs::path moov_first = WriteSeekClip(dir, "b.mov", /*faststart=*/true);
  const fs::path cut2 = Truncate(moov_first, "cut2.mov", 0.6);
  ExpectError([&] { VideoReader r(cut2.string()); }, "cut2.mov", "truncated file");
  ExpectError([&] { ScanVideoTimestamps(cut2.string()); }, "cut2.mov", "but the file ends at byte");
}

TEST_F(BadInput, MissingStreams) {
  ClipWriterOptions o;
  o.width = kW;
  o.height = kH;
  const fs::path video_only = dir / "silent.mov";
  {
    ClipWriter w(video_only, o);
    for (int i = 0; i < 4; ++i) w.WriteVideoFrameTicks(test::PatternFrame(kW, kH, i, -1), i * 3);
    w.Finish();
  }
  ExpectError([&] { ReadAudio(video_only.string()); }, "silent.mov", "no audio stream");
  ClipWriterOptions ao;
  ao.audio_codec = AudioCodec::kPcm16;
  const fs::path audio_only = dir / "sound.mov";
  {
    ClipWriter w(audio_only, ao);
    w.WriteAudio(test::ClickTrack(48000, 4800, 0, 0.05));
    w.Finish();
  }
  ExpectError([&] { VideoReader r(audio_only.string()); }, "sound.mov", "no video stream");
}

TEST_F(BadInput, UnknownCodec) {
  const fs::path src = WriteSeekClip(dir, "good.mov");
  std::ifstream in(src, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const auto pos = bytes.find("avc1");
  ASSERT_NE(pos, std::string::npos);
  bytes.replace(pos, 4, "zzzz");  // the sample description names a codec nobody knows
  const fs::path odd = Write("odd.mov", bytes);
  ExpectError([&] { VideoReader r(odd.string()); }, "odd.mov", "unknown codec");
  ExpectError([&] { VideoReader r(odd.string()); }, "odd.mov", "zzzz");
  // Its audio is still fine.
  EXPECT_GT(ReadAudio(odd.string()).frames(), 0);
}

TEST(Options, ChecksRejectBadValues) {
  VideoReaderOptions v;
  v.width = -1;
  EXPECT_THROW(v.Check(), Error);
  AudioReaderOptions a;
  a.sample_rate_hz = -5;
  try {
    a.Check();
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::kUsage);
    EXPECT_EQ(e.component(), "media.audio");
  }
}

// RGB comes straight from swscale in the other channel order: the same picture as BGR.
TEST(VideoReader, RgbIsBgrWithItsChannelsSwapped) {
  VideoReaderOptions ob, orgb;
  ob.width = orgb.width = 101;
  ob.height = orgb.height = 57;
  orgb.pixel_format = PixelFormat::kRgb;
  VideoReader rb(test::DataPath("with-gps.mov").string(), ob),
      rr(test::DataPath("with-gps.mov").string(), orgb);
  VideoFrame fb, fr;
  int n = 0;
  while (rb.Read(&fb) && rr.Read(&fr)) {
    cv::Mat swapped, diff;
    cv::cvtColor(fb.image, swapped, cv::COLOR_BGR2RGB);
    cv::absdiff(swapped, fr.image, diff);
    double worst = 0;
    cv::minMaxLoc(diff.reshape(1), nullptr, &worst);
    ASSERT_LE(worst, 1.0) << "frame " << n;
    ASSERT_GT(cv::norm(fb.image, fr.image, cv::NORM_L1), 0.0)
        << "frame " << n << ": the order did not change";
    ++n;
  }
  EXPECT_EQ(n, 120);
}

}  // namespace
}  // namespace avd::media

namespace avd::media {
namespace {

// Odd sizes (568 wide: rows not a multiple of the SIMD width) at native and scaled size, in BGR
// and gray: every frame decodes, with the size asked for.
TEST(VideoReader, EveryFrameOfTheRealClipAtOddSizes) {
  for (const auto& [w, h, fmt] :
       std::vector<std::tuple<int, int, PixelFormat>>{{0, 0, PixelFormat::kBgr},
                                                      {0, 0, PixelFormat::kGray},
                                                      {101, 57, PixelFormat::kBgr},
                                                      {101, 57, PixelFormat::kGray}}) {
    VideoReaderOptions o;
    o.width = w;
    o.height = h;
    o.pixel_format = fmt;
    VideoReader r(test::DataPath("with-gps.mov").string(), o);
    VideoFrame f;
    int n = 0;
    while (r.Read(&f)) {
      ASSERT_EQ(f.image.cols, w ? w : 568);
      ASSERT_EQ(f.image.rows, h ? h : 320);
      ASSERT_TRUE(f.image.isContinuous());
      ++n;
    }
    EXPECT_EQ(n, 120);
  }
}

// The gray fast path (luma straight from the decoder, range-mapped) shows what the BGR path
// shows converted to gray, native and scaled. Not exactly: the clip is BT.709 and the BGR path
// goes through RGB (the round trip alone is off by ~1-2 levels on average); a missing range
// expansion would be 8 or more.
TEST(VideoReader, GrayFastPathMatchesBgrToGray) {
  for (const auto& [w, h] : std::vector<std::pair<int, int>>{{0, 0}, {101, 57}}) {
    VideoReaderOptions ob, og;
    ob.width = og.width = w;
    ob.height = og.height = h;
    og.pixel_format = PixelFormat::kGray;
    VideoReader rb(test::DataPath("with-gps.mov").string(), ob),
        rg(test::DataPath("with-gps.mov").string(), og);
    VideoFrame fb, fg;
    int n = 0;
    while (rb.Read(&fb) && rg.Read(&fg)) {
      cv::Mat ref, diff;
      cv::cvtColor(fb.image, ref, cv::COLOR_BGR2GRAY);
      cv::absdiff(ref, fg.image, diff);
      ASSERT_LE(cv::mean(diff)[0], 3.0) << "frame " << n << " at " << w << "x" << h;
      ++n;
    }
    EXPECT_EQ(n, 120);
  }
}

// Scaling the 4:2:0 planes first (2x2 boxes, then bilinear) and converting at the output size
// stays near a reference (every frame converted at full size, then area-averaged in RGB): down to
// a third of the source (568 -> 480, 426 and the exact half, 284: one bilinear step after at most
// one box, as 720p -> 480 wide) within 0.6 of a level of swscale's one area pass; at a fifth (101)
// the boxes blur more than one area pass, within 3 levels. A wrong plane, stride, matrix or range
// would be tens of levels off.
TEST(VideoReader, ScaleInYuvStaysNearTheReference) {
  for (const auto& [w, h, fmt] :
       std::vector<std::tuple<int, int, PixelFormat>>{{101, 57, PixelFormat::kBgr},
                                                      {284, 160, PixelFormat::kRgb},
                                                      {426, 240, PixelFormat::kBgr},
                                                      {480, 0, PixelFormat::kBgr}}) {
    VideoReaderOptions full, one, yuv;
    one.width = yuv.width = w;
    one.height = yuv.height = h;
    full.pixel_format = one.pixel_format = yuv.pixel_format = fmt;
    yuv.scale_in_yuv = true;
    VideoReader r0(test::DataPath("with-gps.mov").string(), full);
    VideoReader r1(test::DataPath("with-gps.mov").string(), one);
    VideoReader r2(test::DataPath("with-gps.mov").string(), yuv);
    VideoFrame f0, f1, f2;
    int n = 0;
    double one_err = 0, yuv_err = 0;
    while (r0.Read(&f0)) {
      ASSERT_TRUE(r1.Read(&f1) && r2.Read(&f2));
      ASSERT_EQ(f2.image.size(), f1.image.size());
      ASSERT_EQ(f2.image.type(), f1.image.type());
      cv::Mat ref;
      cv::resize(f0.image, ref, f1.image.size(), 0, 0, cv::INTER_AREA);
      one_err += MeanAbsDiff(f1.image.reshape(1), ref.reshape(1));
      yuv_err += MeanAbsDiff(f2.image.reshape(1), ref.reshape(1));
      ++n;
    }
    ASSERT_EQ(n, 120);
    EXPECT_LE(yuv_err / n, 3.0) << w << "x" << h;
    if (3 * w >= 568) {
      EXPECT_LE(yuv_err / n, one_err / n + 0.6) << w << "x" << h;
    }
    RecordProperty("mean_abs_err_" + std::to_string(w), yuv_err / n);
  }
}

// Read(frame, into): the caller's buffer holds the frame (the scaled path writes straight into
// it, the others copy), with the same pixels as a plain Read; a buffer of the wrong size is
// refused with the file named.
TEST(VideoReader, ReadIntoTheCallersBufferGivesTheSamePixels) {
  const std::string path = test::DataPath("with-gps.mov").string();
  for (const bool scaled : {true, false}) {
    VideoReaderOptions o;
    o.scale_in_yuv = scaled;
    if (scaled) o.width = 284;
    VideoReader plain(path, o), into(path, o);
    VideoFrame f, g;
    int n = 0;
    while (plain.Read(&f)) {
      const cv::Mat buffer(f.image.size(), f.image.type(), cv::Scalar::all(7));
      ASSERT_TRUE(into.Read(&g, buffer));
      ASSERT_EQ(g.image.data, buffer.data) << "frame " << n;
      ASSERT_EQ(g.pts, f.pts);
      ASSERT_EQ(MeanAbsDiff(g.image, f.image), 0.0) << "frame " << n << (scaled ? " scaled" : "");
      ++n;
    }
    EXPECT_EQ(n, 120);
    EXPECT_FALSE(into.Read(&g, cv::Mat(f.image.size(), f.image.type())));
  }
  VideoReader r(path);
  VideoFrame f;
  try {
    r.Read(&f, cv::Mat(10, 10, CV_8UC3));
    ADD_FAILURE() << "a 10x10 buffer for a 568x320 frame was taken";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("with-gps.mov"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("10x10"), std::string::npos) << e.what();
  }
  // The reader goes on with the next frame.
  ASSERT_TRUE(r.Read(&f));
  EXPECT_EQ(f.image.size(), cv::Size(568, 320));
}

// skip_loop_filter: the same frames at the same times with H.264's deblocking left out: the
// pixels move (the option takes effect) but stay within a few levels on average (this Baseline
// clip: 1.5 at full size, 1.2 at half; later frames predict from unfiltered ones, so the
// difference does not shrink much with the size).
TEST(VideoReader, SkippingTheLoopFilterKeepsTheFramesAndTheirTimes) {
  const std::string path = test::DataPath("with-gps.mov").string();
  for (const int width : {0, 284}) {
    VideoReaderOptions plain, skip;
    plain.width = skip.width = width;
    plain.scale_in_yuv = skip.scale_in_yuv = true;
    skip.skip_loop_filter = true;
    VideoReader r0(path, plain), r1(path, skip);
    VideoFrame f0, f1;
    int n = 0;
    double diff = 0;
    while (r0.Read(&f0)) {
      ASSERT_TRUE(r1.Read(&f1));
      ASSERT_EQ(f1.pts, f0.pts);
      ASSERT_EQ(f1.image.size(), f0.image.size());
      diff += MeanAbsDiff(f0.image, f1.image);
      ++n;
    }
    ASSERT_EQ(n, 120);
    EXPECT_FALSE(r1.Read(&f1));
    EXPECT_GT(diff / n, 0.01) << "width " << width << ": the deblocking was not skipped";
    EXPECT_LT(diff / n, 3.0) << "width " << width;
    RecordProperty("mean_abs_diff_" + std::to_string(width), diff / n);
  }
}

// The analysis size: the longer side to max_side_px, both sides even, the aspect kept to a
// pixel; sizes that fit, and 0, left alone.
TEST(VideoReader, FitWithinScalesTheLongerSideAndKeepsSidesEven) {
  EXPECT_EQ(FitWithin(1280, 720, 480), cv::Size(480, 270));
  EXPECT_EQ(FitWithin(720, 1280, 480), cv::Size(270, 480));
  EXPECT_EQ(FitWithin(568, 320, 480), cv::Size(480, 270));   // 270.4 rounds down to even
  EXPECT_EQ(FitWithin(1920, 1080, 101), cv::Size(100, 56));  // 101 is odd: 100
  EXPECT_EQ(FitWithin(400, 300, 480), cv::Size(400, 300));
  EXPECT_EQ(FitWithin(1280, 720, 0), cv::Size(1280, 720));
}

}  // namespace
}  // namespace avd::media
