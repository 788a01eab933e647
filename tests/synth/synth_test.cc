// The physics of avd-synth, not just its files (acceptance 2 of the avd-synth issue).
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "libavd/core/error.h"
#include "libavd/core/json.h"
#include "libavd/core/paths.h"
#include "libavd/lidar/lvx.h"
#include "libavd/media/audio_reader.h"
#include "libavd/media/video_reader.h"
#include "libavd/stereo/depth_map.h"
#include "libavd/synth/audio.h"
#include "libavd/synth/physics.h"
#include "libavd/synth/render.h"
#include "libavd/synth/rng.h"
#include "libavd/synth/sensors.h"
#include "libavd/synth/session.h"
#include "support/test_support.h"

namespace avd::synth {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

// A small, fast session: 320x180, 1.2 s clips, a short lidar scan.
SynthOptions Small(const fs::path& out, int clips, uint64_t seed) {
  SynthOptions o;
  o.out_dir = out;
  o.clips = clips;
  o.seed = seed;
  o.width = 320;
  o.height = 180;
  o.duration_s = 1.2;
  o.preset = "ultrafast";
  o.lidar_scan_s = 0.3;
  o.progress = false;
  return o;
}

json Load(const fs::path& p) { return json::parse(ReadFile(p)); }

TEST(Physics, TrajectoryLandsOnTheAnchorAndBouncesWithItsRestitution) {
  for (const ObjectSpec& obj : Objects()) {
    TrajectoryParams p;
    p.object = &obj;
    p.restitution = 0.6;
    p.ground_z_m = -1.35;
    p.first_contact_point = Eigen::Vector3d(20, 3, -1.35);
    p.t_first_contact_s = 0.8123;
    p.velocity_in = Eigen::Vector3d(0.5, -0.3, -3.5);
    p.rotation_at_contact =
        Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
    p.spin_in = Eigen::Vector3d(3, -5, 2);
    p.t_end_s = 2.0;
    const Trajectory t = Trajectory::Plan(p);
    ASSERT_GE(t.contacts().size(), 2u) << obj.id;
    const Contact& c0 = t.contacts()[0];
    EXPECT_NEAR(c0.t_s, 0.8123, 1e-12);
    EXPECT_LT((c0.point_m - p.first_contact_point).norm(), 1e-9) << obj.id;
    EXPECT_NEAR(c0.impact_speed_m_s, 3.5, 1e-9);
    EXPECT_NEAR(c0.out_speed_m_s, 2.1, 1e-9);
    // Continuous through the contact, and never below the ground.
    EXPECT_LT((t.At(c0.t_s - 1e-7).center - t.At(c0.t_s + 1e-7).center).norm(), 1e-5);
    EXPECT_NEAR(t.release_s(), 0.8123 - 3.5 / kGravity_m_s2, 1e-12);
    EXPECT_NEAR(t.Velocity(t.release_s()).z(), 0.0, 1e-9) << "let go at the top of the flight";
    for (double tt = t.release_s(); tt < 2.0; tt += 0.001) {
      const Pose pose = t.At(tt);
      EXPECT_GT(pose.center.z() + LowestPointOffset(obj, pose.rotation).z(), p.ground_z_m - 2e-3)
          << obj.id << " t=" << tt;
    }
    // The second contact touches the ground, at the impact speed the first one sent it off with.
    const Contact& c1 = t.contacts()[1];
    EXPECT_NEAR(c1.point_m.z(), p.ground_z_m, 1e-6) << obj.id;
    // Ballistic in between: what it gains or loses in speed is the height its centre fell (the
    // lowest point shifts as it spins, most for the long lopsided objects).
    EXPECT_NEAR(c1.impact_speed_m_s * c1.impact_speed_m_s,
                2.1 * 2.1 + 2 * kGravity_m_s2 * (c0.center_m.z() - c1.center_m.z()), 1e-6)
        << obj.id;
    // Independently of how Plan solved it: scanning the planned flight (0.1 ms steps), the
    // lowest point meets the ground again at c1's time and not before, and the centre then falls
    // at c1's impact speed.
    auto gap_m = [&](double tt) {
      const Pose pose = t.At(tt);
      return pose.center.z() + LowestPointOffset(obj, pose.rotation).z() - p.ground_z_m;
    };
    double first_touch_s = -1;
    for (double tt = c0.t_s + 1e-3; tt < c1.t_s - 1e-4 && first_touch_s < 0; tt += 1e-4) {
      if (gap_m(tt) <= 0) first_touch_s = tt;
    }
    EXPECT_LT(first_touch_s, 0) << obj.id << ": touches the ground at " << first_touch_s
                                << " s, before the planned " << c1.t_s;
    EXPECT_NEAR(gap_m(c1.t_s), 0.0, 1e-9) << obj.id;
    const double h = 1e-6;
    EXPECT_NEAR((t.At(c1.t_s - 2 * h).center.z() - t.At(c1.t_s - h).center.z()) / h,
                c1.impact_speed_m_s, 1e-4)
        << obj.id;
    // Its centre's height at rest on the ground lies in (0, BoundingRadius]: so much can it differ.
    EXPECT_NEAR(c1.impact_speed_m_s, 2.1, 2 * kGravity_m_s2 * BoundingRadius(obj) / 2.1) << obj.id;
  }
}

TEST(Physics, LowestPointIsWhereTheRenderedSolidEndsForEveryPart) {
  // The ground contact (physics) and the silhouette (renderer) must agree on the object's
  // geometry, compounds included: rays cast upwards from under the object in a 1 mm grid first
  // hit it no lower than LowestPointOffset, and some hit within a few millimetres of it.
  Rng rng(5);
  for (const ObjectSpec& obj : Objects()) {
    for (int trial = 0; trial < 3; ++trial) {
      const Eigen::Matrix3d r =
          Eigen::AngleAxisd(
              rng.Uniform(0, 6.28),
              Eigen::Vector3d(rng.Normal(0, 1), rng.Normal(0, 1), rng.Normal(0, 1)).normalized())
              .toRotationMatrix();
      const Eigen::Vector3d low = LowestPointOffset(obj, r);
      const double br = BoundingRadius(obj);
      double lowest_hit = std::numeric_limits<double>::infinity();
      for (double x = low.x() - 0.02; x <= low.x() + 0.02; x += 0.001) {
        for (double y = low.y() - 0.02; y <= low.y() + 0.02; y += 0.001) {
          const Eigen::Vector3d o_w(x, y, -2 * br), d_w(0, 0, 1);
          double s;
          Eigen::Vector3d p, n;
          if (IntersectObject(obj, r.transpose() * o_w, r.transpose() * d_w, &s, &p, &n)) {
            lowest_hit = std::min(lowest_hit, o_w.z() + s);
          }
        }
      }
      EXPECT_GE(lowest_hit, low.z() - 1e-9) << obj.id;
      EXPECT_LT(lowest_hit, low.z() + 3e-3) << obj.id;
      EXPECT_LE(low.norm(), br + 1e-9) << obj.id;
    }
  }
}

TEST(Audio, ImpactStartsExactlyAtItsArrival) {
  for (const MaterialSpec& m : Materials()) {
    for (double t_arrival : {0.1000001, 0.1234567, 0.25001}) {
      std::vector<float> out(48000, 0.0f);
      ImpactParams p;
      p.material = &m;
      p.range_m = 10;
      p.t_arrival_s = t_arrival;
      AddImpact(p, 48000, 0.0, &out);
      size_t first = 0;
      while (first < out.size() && out[first] == 0.0f) ++first;
      EXPECT_EQ(first, static_cast<size_t>(std::ceil(t_arrival * 48000)))
          << m.name << " " << t_arrival;
      float peak = 0;
      for (float v : out) peak = std::max(peak, std::abs(v));
      EXPECT_NEAR(peak, ImpactPeak(p), 1e-6);
    }
  }
}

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

TEST(Render, CentroidFollowsTheAnalyticTrajectory) {
  SynthOptions o = Small("unused", 6, 11);
  o.noise_sigma = 0;
  o.exposure_s = 1.0 / 480;
  const SessionPlan plan = PlanSession(o);
  int checked = 0;
  double worst = 0;
  for (const ClipPlan& c : plan.clips) {
    // A lopsided compound's silhouette centroid is not its centre of mass's image.
    if (c.object->parts.size() > 1) continue;
    const FrameRenderer r(c, plan.anchors, plan.rig, /*sensor_noise=*/false);
    for (size_t i = 0; i < c.frame_ticks.size(); i += 7) {
      const double t = c.FramePts(i);
      bool near_contact = false;
      for (const Contact& k : c.trajectory.contacts())
        near_contact |= std::abs(k.t_s - t) < 0.6 * c.exposure_s;
      near_contact |= std::abs(c.trajectory.release_s() - t) < 0.6 * c.exposure_s;
      if (near_contact) continue;
      const RenderedFrame f = r.Render(i);
      if (f.coverage.empty()) continue;
      const cv::Moments m = cv::moments(f.coverage);
      if (m.m00 < 30) continue;  // mostly out of view
      const cv::Rect& roi = f.roi;
      if (roi.x == 0 || roi.y == 0 || roi.x + roi.width == o.width ||
          roi.y + roi.height == o.height)
        continue;
      // The blurred image's centroid is the mean position over the exposure.
      Eigen::Vector2d mean(0, 0);
      for (int k = 0; k < 16; ++k) {
        Eigen::Vector2d uv;
        c.camera.Project(c.trajectory.At(t + c.exposure_s * ((k + 0.5) / 16 - 0.5)).center, &uv);
        mean += uv / 16;
      }
      const Eigen::Vector2d got(roi.x + m.m10 / m.m00, roi.y + m.m01 / m.m00);
      EXPECT_LT((got - mean).norm(), 0.5) << c.id << " (" << c.object->id << ") frame " << i;
      worst = std::max(worst, (got - mean).norm());
      ++checked;
    }
  }
  EXPECT_GT(checked, 50);
  RecordProperty("frames_checked", checked);
  RecordProperty("worst_centroid_error_px", std::to_string(worst));
}

TEST(Lidar, ScanRoundTripsThroughLvx) {
  SynthOptions o = Small("unused", 4, 3);
  const SessionPlan plan = PlanSession(o);
  LidarScanOptions lo;
  lo.duration_s = 0.05;
  const auto pts = ScanLidar(plan.anchors, plan.rig, lo, 99);
  test::TempDir dir;
  lidar::LvxDevice dev;
  dev.type = 6;
  lidar::WriteLvx(dir / "scan.lvx", {dev}, pts);
  lidar::LvxReadOptions ro;
  ro.keep_zero_points = true;
  const lidar::LvxFile f = lidar::ReadLvx(dir / "scan.lvx", ro);
  ASSERT_GE(f.points.size(), pts.size());  // the last package is padded with zero points
  for (size_t i = 0; i < pts.size(); ++i) {
    // Stored in whole millimetres.
    EXPECT_NEAR(f.points[i].x, pts[i].x, 0.00051);
    EXPECT_NEAR(f.points[i].y, pts[i].y, 0.00051);
    EXPECT_NEAR(f.points[i].z, pts[i].z, 0.00051);
    EXPECT_EQ(f.points[i].reflectivity, pts[i].reflectivity);
  }
  EXPECT_EQ(f.devices.at(0).type, 6);
  EXPECT_EQ(f.data_types, std::vector<int>{2});
  // The markers stand out: every anchor has bright returns near its board.
  for (const Anchor& a : plan.anchors) {
    int bright = 0;
    for (const auto& p : pts) {
      if (p.reflectivity >= 150 &&
          (Eigen::Vector3d(p.x, p.y, p.z) - a.marker.center_m).norm() < 1.0)
        ++bright;
    }
    EXPECT_GT(bright, 0) << a.id;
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
