// Recorded impacts in the synth (synth/impact_bank.cc): the onset rule, sub-sample placement by
// band-limited resampling, the bank's per-material draws and its errors.
#include "libavd/synth/impact_bank.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numbers>

#include "libavd/core/error.h"
#include "libavd/media/sound_file.h"
#include "libavd/synth/audio.h"
#include "support/test_support.h"

namespace avd::synth {
namespace {
namespace fs = std::filesystem;
const fs::path kBank = fs::path(AVD_SOURCE_DIR) / "data" / "impacts";

TEST(ImpactBank, OnsetIsTheFirstSampleOverTheShareOfThePeak) {
  const std::vector<double> x = {0.0, 0.01, -0.019, 0.021, 0.5, -1.0, 0.3};
  EXPECT_EQ(OnsetIndex(x, 0.02), 3);   // 0.021 > 0.02 x 1.0; -0.019 is not
  EXPECT_EQ(OnsetIndex(x, 0.015), 2);  // |-0.019| counts: the rule is on the magnitude
  EXPECT_EQ(OnsetIndex(x, 0.6), 5);
}

// A band-limited test signal (three partials under 10 kHz, faded in by a slow Hann ramp so it
// has no edge) is known everywhere: resampled from 44.1 to 48 kHz with its onset at an arbitrary
// instant, every output sample must equal the continuous signal at that sample's time.
TEST(ImpactBank, PlacementIsSubSampleExactAcrossRates) {
  auto signal = [](double t) {  // t: seconds from the recording's start
    if (t <= 0 || t >= 0.05) return 0.0;
    const double ramp = 0.5 - 0.5 * std::cos(2 * std::numbers::pi * t / 0.05);
    return ramp * (std::sin(2 * std::numbers::pi * 700 * t) +
                   0.5 * std::sin(2 * std::numbers::pi * 3100 * t + 0.3) +
                   0.25 * std::sin(2 * std::numbers::pi * 9000 * t + 1.1));
  };
  for (int rate_in : {44100, 48000, 96000}) {
    RecordedImpact rec;
    rec.rate_hz = rate_in;
    for (int i = 0; i < static_cast<int>(0.05 * rate_in); ++i)
      rec.samples.push_back(signal(static_cast<double>(i) / rate_in));
    rec.onset_index = OnsetIndex(rec.samples, 0.02);
    rec.onset_s = static_cast<double>(rec.onset_index) / rate_in;
    const double t_onset = 0.1234567;  // where the onset sample must land (out clock)
    std::vector<double> out(48000, 0.0);
    AddRecording(rec, 1.0, t_onset, 48000, 0.0, &out);
    double worst = 0;
    for (size_t i = 0; i < out.size(); ++i) {
      const double t_rec = static_cast<double>(i) / 48000 - (t_onset - rec.onset_s);
      worst = std::max(worst, std::abs(out[i] - signal(t_rec)));
    }
    // The 20 kHz band edge and the kernel's window bound the error; 1e-3 of a unit peak is
    // 0.03 samples of timing at the 9 kHz partial.
    EXPECT_LT(worst, 1e-3) << rate_in << " Hz";
  }
}

TEST(ImpactBank, LoadsTheReferenceBankWithItsOnsetTruths) {
  ImpactBankOptions o;
  o.dir = kBank;
  const ImpactBank bank = ImpactBank::Load(o);
  ASSERT_EQ(bank.recordings().size(), 10u);
  for (const RecordedImpact& r : bank.recordings()) {
    EXPECT_EQ(r.rate_hz, 44100) << r.name;
    EXPECT_EQ(r.sha256.size(), 64u) << r.name;
    // The rule, checked against the samples: nothing before the onset reaches 2 % of the peak.
    for (int64_t i = 0; i < r.onset_index; ++i)
      ASSERT_LE(std::abs(r.samples[static_cast<size_t>(i)]), 0.02 * r.peak) << r.name << " " << i;
    EXPECT_GT(std::abs(r.samples[static_cast<size_t>(r.onset_index)]), 0.02 * r.peak) << r.name;
  }
  // The door's lead-in is long (data/impacts/README.md: 5.1 ms of quieter sound first).
  const auto door =
      std::find_if(bank.recordings().begin(), bank.recordings().end(),
                   [](const RecordedImpact& r) { return r.name == "perc_door.flac"; });
  ASSERT_NE(door, bank.recordings().end());
  EXPECT_NEAR(door->onset_s * 1e3, 5.12, 0.05);
}

TEST(ImpactBank, MapsMaterialsToTheirFilesAndTheRestToAll) {
  ImpactBankOptions o;
  o.dir = kBank;
  o.by_material = {{"wood", {"perc_door.flac", "tbd_perc_tap_1.flac"}}};
  const ImpactBank bank = ImpactBank::Load(o);
  EXPECT_EQ(bank.ForMaterial("wood").size(), 2u);
  EXPECT_EQ(bank.ForMaterial("metal").size(), 10u);
  for (uint64_t d = 0; d < 50; ++d) {
    const std::string& name = bank.recordings()[bank.Draw("wood", d * 0x9E3779B97F4A7C15ULL)].name;
    EXPECT_TRUE(name == "perc_door.flac" || name == "tbd_perc_tap_1.flac") << name;
  }
}

TEST(ImpactBank, BadBanksAreErrorsNamingTheFile) {
  const test::TempDir tmp;
  const fs::path dir = tmp.path();
  ImpactBankOptions o;
  o.dir = dir;
  EXPECT_THROW(
      {
        try {
          ImpactBank::Load(o);
        } catch (const Error& e) {
          EXPECT_NE(std::string(e.what()).find("no .flac or .wav"), std::string::npos) << e.what();
          throw;
        }
      },
      Error);
  // A silent recording is no impact.
  media::AudioBuffer silent;
  silent.sample_rate_hz = 48000;
  silent.channels = 1;
  silent.samples.assign(4800, 0.0f);
  media::WriteSoundFile(dir / "silent.wav", silent, media::SoundFormat::kWavPcm16);
  try {
    ImpactBank::Load(o);
    ADD_FAILURE() << "a silent bank loaded";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("silent.wav"), std::string::npos) << e.what();
  }
  // A map naming a file the folder does not hold.
  o.dir = kBank;
  o.by_material = {{"foam", {"no_such.flac"}}};
  try {
    ImpactBank::Load(o);
    ADD_FAILURE() << "a map to a missing file loaded";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no_such.flac"), std::string::npos) << e.what();
  }
}

// AddImpact with a recording: the level is the modal sound's at that range and speed, and the
// onset sample (2 % of the peak) lands within a sample of the arrival time.
TEST(ImpactBank, RecordedImpactsKeepTheirLevelAndOnset) {
  ImpactBankOptions o;
  o.dir = kBank;
  const ImpactBank bank = ImpactBank::Load(o);
  int unsteady = 0;
  for (const RecordedImpact& r : bank.recordings()) {
    for (double t_arrival : {0.2000001, 0.3141592}) {
      ImpactParams p;
      p.material = &MaterialByName("wood");
      p.range_m = 3;
      p.t_arrival_s = t_arrival;
      p.air_absorption = false;
      p.recording = &r;
      std::vector<float> out(48000 * 3, 0.0f);
      AddImpact(p, 48000, 0.0, &out);
      double peak = 0;
      for (float v : out) peak = std::max(peak, static_cast<double>(std::abs(v)));
      EXPECT_NEAR(peak, ImpactPeak(p), 1e-6) << r.name;
      std::vector<double> y(out.begin(), out.end());
      const double t_on = static_cast<double>(OnsetIndex(y, 0.02)) / 48000;
      // Where the rule itself is steady on the recording (the same sample at 1.9 and 2.1 %), it
      // finds the placed onset within the sample grid's offset; a lead-in that hovers at 2 % of
      // the peak for many samples (perc_snap) moves with any resampling and is not checked here.
      if (OnsetIndex(r.samples, 0.019) != OnsetIndex(r.samples, 0.021)) {
        ++unsteady;
        continue;
      }
      EXPECT_NEAR(t_on, t_arrival, 1.5 / 48000) << r.name;
    }
  }
  EXPECT_LE(unsteady, 2 * 2);  // at most two files of the ten, each at both arrivals
}

}  // namespace
}  // namespace avd::synth
