// Whole synthetic sessions (synth/session.cc): layout and schemas, sound and contact truth in the
// decoded clips, ZED depth, masks, determinism and safe overwrite.
#include "libavd/synth/session.h"

#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "libavd/core/error.h"
#include "libavd/core/json.h"
#include "libavd/core/paths.h"
#include "libavd/media/audio_reader.h"
#include "libavd/media/video_reader.h"
#include "libavd/stereo/depth_map.h"
#include "libavd/synth/audio.h"
#include "libavd/synth/render.h"
#include "libavd/synth/sensors.h"
#include "support/test_support.h"
#include "synth/synth_support.h"

namespace avd::synth {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;
using test_helpers::Load;
using test_helpers::Small;

TEST(Masks, CocoRleCountsRunsColumnMajorFromBackground) {
  cv::Mat m = cv::Mat::zeros(3, 2, CV_8U);
  m.at<uint8_t>(1, 0) = 1;
  m.at<uint8_t>(2, 0) = 1;
  m.at<uint8_t>(0, 1) = 1;
  // Column 0: 0 1 1, column 1: 1 0 0  ->  runs 1(0) 3(1) 2(0)
  EXPECT_EQ(CocoRle(m), (std::vector<int64_t>{1, 3, 2}));
  m.at<uint8_t>(0, 0) = 1;
  EXPECT_EQ(CocoRle(m).front(), 0) << "a mask that starts with the object starts with an empty run";
  // A region placed in a larger frame encodes as the whole frame would.
  cv::Mat frame = cv::Mat::zeros(9, 7, CV_8U);
  m.copyTo(frame(cv::Rect(2, 4, 2, 3)));
  EXPECT_EQ(CocoRle(m, cv::Rect(2, 4, 2, 3), frame.size()), CocoRle(frame));
}

// Two clean sessions (no noise, no distractor sound; AAC and float audio). Under ctest they come
// from the fixtures fixture_synth_clean_{aac,float} (made once per run by the real avd-synth, with
// tests/data/synth-clean.json: the same options as below); run alone, the binary makes its own.
class SynthSession : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const fs::path aac = test::FixturePath("synth-clean-aac");
    const fs::path flt = test::FixturePath("synth-clean-float");
    if (!aac.empty() && fs::exists(aac / "truth.json") && fs::exists(flt / "truth.json")) {
      s_ = aac;
      f_ = flt;
      return;
    }
    dir_ = new test::TempDir;
    SynthOptions o = Small(dir_->path() / "s", 4, 7);
    o.audio_noise = false;  // clean: the impact alone
    o.sound_distractor_prob = 0.0;
    o.audio_codec = "aac";
    GenerateSession(o);
    SynthOptions f = o;
    f.out_dir = dir_->path() / "f";
    f.audio_codec = "float";
    GenerateSession(f);
    s_ = o.out_dir;
    f_ = f.out_dir;
  }
  static void TearDownTestSuite() { delete dir_; }
  static test::TempDir* dir_;
  static fs::path s_, f_;  // the AAC and the float session
};
test::TempDir* SynthSession::dir_ = nullptr;
fs::path SynthSession::s_, SynthSession::f_;

TEST_F(SynthSession, LayoutAndSchemas) {
  const fs::path s = s_;
  const json session = Load(s / "session.json");
  const json truth = Load(s / "truth.json");
  EXPECT_TRUE(avd::json::Check(session, avd::json::Schema("session")).empty());
  EXPECT_TRUE(avd::json::Check(truth, avd::json::Schema("truth")).empty());
  ASSERT_EQ(session["clips"].size(), 4u);
  for (const json& c : session["clips"]) {
    EXPECT_TRUE(fs::exists(s / c["path"].get<std::string>()));
    EXPECT_TRUE(fs::exists(s / c["zed"]["depth"].get<std::string>()));
  }
  EXPECT_TRUE(fs::exists(s / "lidar" / "scan_000.lvx"));
  for (const json& c : truth["clips"]) {
    EXPECT_TRUE(fs::exists(s / c["masks_file"].get<std::string>()));
    EXPECT_FALSE(c["events"].empty());
  }
  // The clips open in ffprobe.
  const auto r = test::RunCommand("ffprobe -v error -show_entries stream=codec_name -of csv=p=0 " +
                                  test::Quote((s / "clips" / "clip_000.mov").string()));
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("h264"), std::string::npos);
  EXPECT_NE(r.out.find("aac"), std::string::npos);
}

TEST_F(SynthSession, SoundArrivesAtTruthTimeInTheDecodedClip) {
  for (const auto& [name, s] : {std::pair<const char*, fs::path>{"s", s_}, {"f", f_}}) {
    const json truth = Load(s / "truth.json");
    for (const json& c : truth["clips"]) {
      const media::AudioBuffer a = media::ReadAudio((s / c["file"].get<std::string>()).string());
      ASSERT_EQ(a.sample_rate_hz, 48000);
      ASSERT_EQ(a.t0_s, 0.0);
      const json& e = c["events"][0];
      const double t_sound = e["t_sound_s"].get<double>();
      // Onset: the first sample above 10 % of the first impact's peak. Nothing comes before
      // the first impact in a clean clip but AAC's pre-echo, its quantisation noise spread a
      // few ms ahead of a transient at up to about -20 dB (2 % caught it 1.8-3.4 ms early on two
      // clips of another fixture; 10 % is clear of it and still sees a one-sample shift).
      float peak = 0;
      const auto i_sound = static_cast<int64_t>(std::ceil(t_sound * 48000));
      for (int64_t i = i_sound; i < std::min<int64_t>(a.frames(), i_sound + 2400); ++i) {
        peak = std::max(peak, std::abs(a.samples[static_cast<size_t>(i)]));
      }
      int64_t onset = 0;
      while (onset < a.frames() && std::abs(a.samples[static_cast<size_t>(onset)]) < 0.1f * peak)
        ++onset;
      // The synthesised impact rises from zero (a contact force is a smooth pulse): the true
      // onset is the first sample after t_sound; the threshold sees it a little later.
      std::vector<float> ref(static_cast<size_t>(a.frames()), 0.0f);
      ImpactParams p;
      p.material = &MaterialByName(c["material"].get<std::string>());
      for (const ObjectSpec& o : Objects()) {
        if (o.id == c["object"]) p.size_m = CharacteristicSize(o);
      }
      p.impact_speed_m_s = e["impact_speed_m_s"].get<double>();
      p.range_m = e["range_m"].get<double>();
      p.t_arrival_s = t_sound;
      p.seed = e["sound_seed"].get<uint64_t>();  // the same contact noise as the clip's
      AddImpact(p, 48000, 0.0, &ref);
      int64_t ref_onset = 0;
      float ref_peak = 0;
      for (int64_t i = i_sound; i < std::min<int64_t>(a.frames(), i_sound + 2400); ++i) {
        ref_peak = std::max(ref_peak, std::abs(ref[static_cast<size_t>(i)]));
      }
      while (ref_onset < a.frames() &&
             std::abs(ref[static_cast<size_t>(ref_onset)]) < 0.1f * ref_peak)
        ++ref_onset;
      RecordProperty(
          std::string(name) + "_" + c["id"].get<std::string>() + "_onset_minus_truth_samples",
          std::to_string(onset - ref_onset));
      EXPECT_NEAR(static_cast<double>(onset), static_cast<double>(ref_onset), 2.0)
          << name << " " << c["id"] << " " << c["material"] << " t_sound " << t_sound;
      if (std::string(name) == "f") {
        // Float PCM keeps every sample: the first non-zero one is the first at or after t_sound.
        int64_t first = 0;
        while (first < a.frames() && a.samples[static_cast<size_t>(first)] == 0.0f) ++first;
        EXPECT_EQ(first, i_sound) << c["id"] << " t_sound " << t_sound;
      }
    }
  }
}

// --audio-drift-ppm (issue 17): the audio clock runs fast, so each sound is stamped at
// t (1 + ppm 1e-6); truth says the stamped time, and the decoded track holds it there, sample
// exact (float PCM), while the video clock and the draws stay as they were.
TEST(SynthDrift, EachSoundIsStampedOnTheDriftedAudioClock) {
  test::TempDir dir;
  SynthOptions o = Small(dir.path() / "plain", 2, 11);
  o.audio_noise = false;
  o.sound_distractor_prob = 0.0;
  o.audio_codec = "float";
  GenerateSession(o);
  SynthOptions d = o;
  d.out_dir = dir.path() / "drift";
  d.audio_drift_ppm = 800;  // 0.8 ms a second: ~18 samples at a 0.47 s sound
  GenerateSession(d);
  const json plain = Load(o.out_dir / "truth.json"), drift = Load(d.out_dir / "truth.json");
  ASSERT_EQ(plain["clips"].size(), drift["clips"].size());
  int checked = 0;
  for (size_t c = 0; c < drift["clips"].size(); ++c) {
    const json& pc = plain["clips"][c];
    const json& dc = drift["clips"][c];
    EXPECT_EQ(dc["audio_drift_ppm"].get<double>(), 800.0);
    ASSERT_EQ(pc["events"].size(), dc["events"].size());
    if (dc["events"].empty()) continue;
    const json& pe = pc["events"][0];
    const json& de = dc["events"][0];
    EXPECT_EQ(de["t_contact_s"], pe["t_contact_s"]) << "the video clock does not drift";
    EXPECT_EQ(de["t_sound_undrifted_s"].get<double>(), pe["t_sound_s"].get<double>());
    const double t = de["t_sound_s"].get<double>();
    EXPECT_DOUBLE_EQ(t, pe["t_sound_s"].get<double>() * (1 + 800e-6));
    const media::AudioBuffer a =
        media::ReadAudio((d.out_dir / dc["file"].get<std::string>()).string());
    int64_t first = 0;
    while (first < a.frames() && a.samples[static_cast<size_t>(first)] == 0.0f) ++first;
    EXPECT_EQ(first, static_cast<int64_t>(std::ceil(t * 48000))) << dc["id"];
    EXPECT_GT(first, static_cast<int64_t>(std::ceil(pe["t_sound_s"].get<double>() * 48000)) + 10);
    ++checked;
  }
  EXPECT_GT(checked, 0);
  EXPECT_FALSE(plain["clips"][0].contains("t_sound_undrifted_s"));
}

TEST_F(SynthSession, ContactBracketAndMasksFollowTheMotion) {
  const fs::path s = s_;
  const json truth = Load(s / "truth.json");
  for (const json& c : truth["clips"]) {
    const json masks = Load(s / c["masks_file"].get<std::string>());
    media::VideoReader reader((s / c["file"].get<std::string>()).string());
    const auto& ts = reader.Timestamps();
    for (const json& e : c["events"]) {
      const int fe = e["frame_e"], fs_ = e["frame_s"];
      const double tc = e["t_contact_s"];
      ASSERT_LT(static_cast<size_t>(fs_), ts.size());
      EXPECT_LE(ts[static_cast<size_t>(fe)].pts_s, tc);
      EXPECT_GT(ts[static_cast<size_t>(fs_)].pts_s, tc);
      // I_s is the next frame by PTS: nothing decodes between them.
      EXPECT_EQ(fs_, fe + 1);
      EXPECT_LT(ts[static_cast<size_t>(fs_)].pts_s - ts[static_cast<size_t>(fe)].pts_s, 1.5 / 240)
          << c["id"];
      // In the image the object comes down to the contact and goes back up (or stays) after.
      auto cy = [&](int f) {
        const json& b = masks["frames"][static_cast<size_t>(f)]["bbox"];
        return b[1].get<double>() + b[3].get<double>();  // bottom edge
      };
      if (fe >= 3 && fs_ + 3 < static_cast<int>(ts.size())) {
        EXPECT_LT(cy(fe - 3), cy(fe) + 0.5) << c["id"] << " falls before the contact";
        EXPECT_LE(cy(fs_ + 3), cy(fs_) + 0.5) << c["id"] << " rises or rests after it";
      }
    }
  }
}

TEST_F(SynthSession, ZedDepthAtTheAnchorPixelIsTheAnchorDepth) {
  const fs::path s = s_;
  const json session = Load(s / "session.json");
  const json truth = Load(s / "truth.json");
  SynthOptions o = Small("unused", 4, 7);
  const Rig rig = PlanSession(o).rig;
  for (size_t i = 0; i < session["clips"].size(); ++i) {
    const json& c = session["clips"][i];
    const cv::Mat depth = stereo::ReadDepthMap(s / c["zed"]["depth"].get<std::string>());
    const json px = c["zed"]["pixel"];
    const stereo::DepthSample sample = stereo::SampleDepth(depth, px[0], px[1], 2);
    json anchor;
    for (const json& a : truth["anchors"]) {
      if (a["id"] == c["anchor"]) anchor = a;
    }
    const Eigen::Vector3d p(anchor["contact_point_m"][0], anchor["contact_point_m"][1],
                            anchor["contact_point_m"][2]);
    const double z = rig.zed.ToCamera(p).z();
    ASSERT_TRUE(std::isfinite(sample.depth_m)) << c["id"];
    EXPECT_NEAR(sample.depth_m, z, 4 * ZedDepthSigma(z, rig, ZedOptions{}) + 0.002)
        << c["id"] << " at " << z << " m";
  }
}

TEST(Layout, NoBoardHidesAnotherAnchorFromThePhoneOrTheZed) {
  // 160 clips: 80 anchors in the same 60 degrees. From both cameras, the first thing a ray to an
  // anchor's landing spot meets is the ground there, not some nearer board (1.0 m boards at
  // random azimuths within 44 degrees hid about half of them).
  const SessionPlan plan = PlanSession(Small("unused", 160, 23));
  ASSERT_EQ(plan.anchors.size(), 80U);
  int hidden = 0;
  for (const Anchor& a : plan.anchors) {
    for (const Eigen::Vector3d& eye : {plan.rig.phone_m, plan.rig.zed.center_w}) {
      const Eigen::Vector3d to = a.contact_point_m - eye;
      int what = 0;
      const double s = CastStatic(plan.anchors, plan.rig.ground_z(), eye, to.normalized(), &what);
      const bool clear = what == 1 && std::abs(s - to.norm()) < 1e-6 * to.norm() + 1e-6;
      hidden += static_cast<int>(!clear);
    }
  }
  // Not always all of them: 80 boards in 60 degrees leave a few lines no clear azimuth.
  EXPECT_LE(hidden, static_cast<int>(plan.anchors.size()) / 10)
      << "of " << 2 * plan.anchors.size() << " lines of sight";
  RecordProperty("hidden_lines_of_sight", hidden);
}

TEST(SynthDeterminism, SameSeedSameTruthBytes) {
  test::TempDir dir;
  SynthOptions a = Small(dir / "a", 2, 42);
  SynthOptions b = Small(dir / "b", 2, 42);
  SynthOptions c = Small(dir / "c", 2, 43);
  a.jobs = 1;
  b.jobs = 2;  // scheduling does not change the result
  GenerateSession(a);
  GenerateSession(b);
  GenerateSession(c);
  EXPECT_EQ(ReadFile(dir / "a" / "truth.json"), ReadFile(dir / "b" / "truth.json"));
  EXPECT_EQ(ReadFile(dir / "a" / "session.json"), ReadFile(dir / "b" / "session.json"));
  EXPECT_EQ(ReadFile(dir / "a" / "truth" / "clip_000_masks.json"),
            ReadFile(dir / "b" / "truth" / "clip_000_masks.json"));
  EXPECT_NE(ReadFile(dir / "a" / "truth.json"), ReadFile(dir / "c" / "truth.json"));
}

TEST(SynthOutput, RefusesToOverwriteWithoutForceAndKeepsTheOldSession) {
  test::TempDir dir;
  SynthOptions o = Small(dir / "s", 1, 5);
  GenerateSession(o);
  const std::string before = ReadFile(dir / "s" / "truth.json");
  o.seed = 6;
  EXPECT_THROW(GenerateSession(o), Error);
  EXPECT_EQ(ReadFile(dir / "s" / "truth.json"), before);
  o.force = true;
  GenerateSession(o);
  EXPECT_NE(ReadFile(dir / "s" / "truth.json"), before);
  EXPECT_EQ(std::distance(fs::directory_iterator(dir.path()), fs::directory_iterator()), 1)
      << "no staging left";
}

}  // namespace
}  // namespace avd::synth
