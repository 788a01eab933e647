// The real avd-probe binary on good and bad input: exit codes, messages, JSON contract.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "libavd/core/json.h"
#include "libavd/media/clip_writer.h"
#include "support/test_support.h"

namespace avd {
namespace {

using nlohmann::json;
using test::Quote;
using test::RunCommand;

std::string Probe(const std::string& args) {
  return Quote(test::ToolPath("avd-probe").string()) + " " + args;
}

TEST(AvdProbe, JsonHasTheContractKeys) {
  const auto r =
      RunCommand(Probe("--json --frames " + Quote(test::DataPath("with-gps.mov").string())));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json j = json::parse(r.out);
  EXPECT_TRUE(avd::json::Check(j, avd::json::Schema("probe")).empty());
  EXPECT_EQ(j["video"]["codec"], "h264");
  EXPECT_EQ(j["video"]["width"], 568);
  EXPECT_EQ(j["video"]["height"], 320);
  EXPECT_EQ(j["video"]["frames"], 120);
  EXPECT_EQ(j["video"]["start_s"], 0.0);
  EXPECT_EQ(j["video"]["time_base"], "1/600");
  EXPECT_EQ(j["video"]["vfr"], true);
  EXPECT_EQ(j["audio"]["codec"], "aac");
  EXPECT_EQ(j["audio"]["sample_rate"], 44100);
  EXPECT_EQ(j["audio"]["channels"], 1);
  EXPECT_EQ(j["audio"]["start_s"], 0.0);
  EXPECT_GT(j["audio"]["samples"].get<int64_t>(), 0);
  EXPECT_EQ(j["device"]["make"], "Apple");
  EXPECT_EQ(j["device"]["model"], "iPhone 6");
  EXPECT_EQ(j["av_offset_s"], 0.0);
  ASSERT_EQ(j["frames"].size(), 120u);
  EXPECT_EQ(j["frames"][1]["index"], 1);
  EXPECT_NEAR(j["frames"][1]["pts_s"].get<double>(), 20.0 / 600, 1e-12);
  EXPECT_EQ(j["frames"][0]["key"], true);
}

TEST(AvdProbe, TextReportAndHelpAndVersion) {
  auto r = RunCommand(Probe(Quote(test::DataPath("with-gps.mov").string())));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("Apple iPhone 6"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("time base 1/600, 120 frames"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("warning: video runs at 29.99 fps"), std::string::npos) << r.out;
  r = RunCommand(Probe("--help"));
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("--frames"), std::string::npos);
  EXPECT_NE(r.out.find("--json"), std::string::npos);
  r = RunCommand(Probe("--version"));
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_EQ(r.out.rfind("avd-probe 0.", 0), 0u) << r.out;
}

TEST(AvdProbe, UsageErrorsExitWith2) {
  EXPECT_EQ(RunCommand(Probe("")).exit_code, 2);
  EXPECT_EQ(RunCommand(Probe("--no-such-flag x.mov")).exit_code, 2);
}

class AvdProbeBadInput : public ::testing::Test {
 protected:
  test::TempDir dir;
  void ExpectFailure(const std::string& path, const std::string& needle) {
    const auto r = RunCommand(Probe(Quote(path)));
    EXPECT_EQ(r.exit_code, 1) << r.err;
    EXPECT_EQ(r.out, "");
    EXPECT_NE(r.err.find("avd-probe: error: "), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(path), std::string::npos) << r.err;
    EXPECT_NE(r.err.find(needle), std::string::npos) << r.err;
  }
  std::filesystem::path Clip(const std::string& name, bool faststart = false) {
    media::ClipWriterOptions o;
    o.width = 64;
    o.height = 48;
    o.audio_codec = media::AudioCodec::kAac;
    o.faststart = faststart;
    const auto p = dir / name;
    media::ClipWriter w(p, o);
    for (int i = 0; i < 48; ++i)
      w.WriteVideoFrameTicks(test::PatternFrame(64, 48, i, -1), (5 * i + 1) / 2);
    w.WriteAudio(std::vector<float>(9600, 0.0f));
    w.Finish();
    return p;
  }
  std::filesystem::path Bytes(const std::string& name, const std::string& bytes) {
    const auto p = dir / name;
    std::ofstream(p, std::ios::binary) << bytes;
    return p;
  }
  std::string Slurp(const std::filesystem::path& p) {
    std::ifstream in(p, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  }
};

TEST_F(AvdProbeBadInput, ZeroByteFile) {
  ExpectFailure(Bytes("zero.mov", "").string(), "file is empty (0 bytes)");
}

TEST_F(AvdProbeBadInput, TruncatedFiles) {
  const std::string whole = Slurp(Clip("a.mov"));
  ExpectFailure(Bytes("cut.mov", whole.substr(0, whole.size() / 2)).string(),
                "truncated or incomplete MOV/MP4");
  const std::string fast = Slurp(Clip("b.mov", /*faststart=*/true));
  ExpectFailure(Bytes("cut2.mov", fast.substr(0, fast.size() * 2 / 3)).string(), "truncated file");
}

TEST_F(AvdProbeBadInput, NonMediaFile) {
  ExpectFailure(Bytes("readme.mov", "# not a clip\nsome text\n").string(), "not a media file");
}

TEST_F(AvdProbeBadInput, UnknownCodec) {
  std::string bytes = Slurp(Clip("c.mov"));
  bytes.replace(bytes.find("avc1"), 4, "zzzz");
  ExpectFailure(Bytes("odd.mov", bytes).string(), "unknown codec");
}

TEST_F(AvdProbeBadInput, MissingFileAndUrl) {
  ExpectFailure((dir / "absent.mov").string(), "no such file");
  ExpectFailure("http://127.0.0.1:9/clip.mov", "not a local file");
  ExpectFailure("concat:a.mov|b.mov", "not a local file");
}

TEST_F(AvdProbeBadInput, MissingStreamsAreWarningsNotFailures) {
  media::ClipWriterOptions o;
  o.audio_codec = media::AudioCodec::kPcm16;
  const auto p = dir / "sound-only.mov";
  {
    media::ClipWriter w(p, o);
    w.WriteAudio(std::vector<float>(4800, 0.0f));
    w.Finish();
  }
  const auto r = RunCommand(Probe("--json " + Quote(p.string())));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json j = json::parse(r.out);
  EXPECT_TRUE(j["video"].is_null());
  EXPECT_TRUE(j["av_offset_s"].is_null());
  EXPECT_NE(j["warnings"].dump().find("no video stream"), std::string::npos);
}

}  // namespace
}  // namespace avd
