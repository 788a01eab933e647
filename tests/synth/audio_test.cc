// The synth's impact sounds (synth/audio.cc): an impact starts at its arrival time.
#include "libavd/synth/audio.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "libavd/synth/catalogue.h"
#include "libavd/synth/scene.h"

namespace avd::synth {
namespace {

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

// audio.modal_attack_contacts: the modal sound rises over k contact durations (raised cosine),
// still from its arrival, and reaches the same peak; its first millisecond is quieter than the
// plain sound's.
TEST(Audio, ModalAttackRisesOverTheContactDurations) {
  const MaterialSpec& foam = MaterialByName("foam");  // 3 ms contact: a 9 ms rise at k = 3
  ImpactParams p;
  p.material = &foam;
  p.range_m = 5;
  p.t_arrival_s = 0.1000003;
  p.air_absorption = false;
  std::vector<float> plain(48000, 0.0f), slow(48000, 0.0f);
  AddImpact(p, 48000, 0.0, &plain);
  p.attack_contacts = 3;
  AddImpact(p, 48000, 0.0, &slow);
  const auto i0 = static_cast<size_t>(std::ceil(p.t_arrival_s * 48000));
  EXPECT_EQ(slow[i0 - 1], 0.0f);
  float peak_plain = 0, peak_slow = 0;
  double early_plain = 0, early_slow = 0;
  for (size_t i = 0; i < plain.size(); ++i) {
    peak_plain = std::max(peak_plain, std::abs(plain[i]));
    peak_slow = std::max(peak_slow, std::abs(slow[i]));
    if (i >= i0 && i < i0 + 48) {  // the first millisecond
      early_plain += plain[i] * plain[i];
      early_slow += slow[i] * slow[i];
    }
  }
  EXPECT_NEAR(peak_slow, peak_plain, 1e-6);  // both at the level of that range
  EXPECT_LT(early_slow, 0.2 * early_plain);  // sin^2 of at most pi/18 rad: under 3 %
}

// A clip of `events` (time of arrival, impact speed) of one object at 3 m, rendered with the
// band SNR measured at band_hz.
std::vector<EventTruth> Rendered(const char* material,
                                 const std::vector<std::pair<double, double>>& events,
                                 double band_hz, double attack_contacts = 0) {
  ClipPlan clip;
  clip.material = &MaterialByName(material);
  clip.object = &Objects().front();
  clip.duration_s = 1.0;
  clip.noise_rms = 2e-4;
  for (const auto& [t, v] : events) {
    EventTruth e;
    e.index = static_cast<int>(clip.events.size());
    e.t_sound_s = t;
    e.impact_speed_m_s = v;
    e.range_m = 3;
    e.point_m = Eigen::Vector3d::Zero();
    clip.events.push_back(e);
  }
  ClipAudioOptions o;
  o.distractors = false;
  o.band_hz = band_hz;
  o.modal_attack_contacts = attack_contacts;
  RenderClipAudio(&clip, o);
  return clip.events;
}

// EventTruth::band_snr_db: an event's sound in the onset detector's band against the rest of the
// track before it. A soft bounce 150 ms after a hard metal hit is heard against that hit's ring,
// not against the quiet noise alone; a foam hit's modes lie under the band.
TEST(Audio, AudibilityIsMeasuredInTheDetectorsBandAgainstWhatRingsBeforeIt) {
  const double alone = Rendered("metal", {{0.35, 0.5}}, 300).front().band_snr_db;
  const std::vector<EventTruth> both = Rendered("metal", {{0.2, 4.0}, {0.35, 0.5}}, 300);
  ASSERT_TRUE(std::isfinite(alone));
  EXPECT_GT(alone, 20);                        // over the noise alone: plainly audible
  EXPECT_LT(both[1].band_snr_db, alone - 15);  // under the ring of the first hit
  EXPECT_NEAR(both[0].band_snr_db, Rendered("metal", {{0.2, 4.0}}, 300).front().band_snr_db,
              1e-9);  // nothing rings before the first
  EXPECT_TRUE(std::isnan(Rendered("metal", {{0.2, 4.0}}, 0).front().band_snr_db));
  // Band against broadband (peak over the noise RMS): the 300 Hz high-pass takes most of the
  // wind, so a metal hit gains; a foam hit's modes lie under it and it gains much less.
  auto gain_db = [](const char* material) {
    const EventTruth e = Rendered(material, {{0.2, 3.0}}, 300).front();
    return e.band_snr_db - 20 * std::log10(e.peak_level / 2e-4);
  };
  EXPECT_GT(gain_db("metal"), gain_db("foam") + 5);
  EXPECT_LT(gain_db("foam"), 2);
}

// EventTruth::band_audible_lag_s: how long after its truth an event's own sound first stands as
// loud as its band's background over 0.5 ms. A modal hit is at full strength in its first sample;
// shaped to rise over its contacts, a soft hit takes longer to clear the noise than a hard one,
// and no hit longer than its rise (at full strength it is far over the noise).
TEST(Audio, AudibleLagIsHowLongTheSoundTakesToClearItsBackground) {
  const double rise_s = 4 * MaterialByName("wood").contact_s;
  const double instant = Rendered("wood", {{0.3, 3.0}}, 300).front().band_audible_lag_s;
  const double hard = Rendered("wood", {{0.3, 3.0}}, 300, 4).front().band_audible_lag_s;
  const EventTruth soft = Rendered("wood", {{0.3, 0.03}}, 300, 4).front();
  ASSERT_TRUE(std::isfinite(instant) && std::isfinite(hard) &&
              std::isfinite(soft.band_audible_lag_s));
  EXPECT_LT(instant, 0.05e-3);
  EXPECT_GT(soft.band_snr_db, 15);                    // plainly audible (19 dB) ...
  EXPECT_GT(soft.band_audible_lag_s, hard + 0.3e-3);  // ... but later out of the noise
  EXPECT_LT(soft.band_audible_lag_s, rise_s);
  EXPECT_TRUE(std::isnan(Rendered("wood", {{0.3, 3.0}}, 0).front().band_audible_lag_s));
}

}  // namespace
}  // namespace avd::synth
