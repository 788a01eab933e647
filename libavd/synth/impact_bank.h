// Recorded impact sounds for avd-synth (`--impacts DIR`): a bank of FLAC/WAV recordings, each
// with its onset truth, drawn per material and placed into a clip's audio at the exact arrival
// time. Real knocks, taps and drum hits rise from their first sound to half their peak over 0.1
// to tens of ms, where the modal synthesis starts at full strength: the onset detector must be
// measured on sounds like these (docs/synth.md, "Recorded impacts").
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace avd::synth {

// One recording, mixed to mono (the mean of its channels) at its own rate.
struct RecordedImpact {
  std::string name;    // file name inside the bank's folder ("perc_door.flac")
  std::string sha256;  // of the file's bytes: truth.json says exactly what was used
  int rate_hz = 0;
  std::vector<double> samples;
  double peak = 0;  // max |sample|
  // The onset truth: the first sample whose magnitude exceeds onset_frac × peak (the documented
  // rule, ImpactBankOptions::onset_frac), as an index and as seconds from the file's start.
  int64_t onset_index = 0;
  double onset_s = 0;
};

struct ImpactBankOptions {
  std::filesystem::path dir;  // every *.flac / *.wav in it (not its sub-folders)
  // material -> file names in `dir`; a material it does not name draws from every file.
  std::map<std::string, std::vector<std::string>> by_material;
  double onset_frac = 0.02;  // the onset truth's share of the peak
  void Check() const;
};

class ImpactBank {
 public:
  // Reads and checks every recording; an unreadable, silent or mapped-but-missing file is an
  // error naming it (component "synth.impacts").
  static ImpactBank Load(const ImpactBankOptions& options);

  const std::vector<RecordedImpact>& recordings() const { return recordings_; }
  // The recordings a material draws from (indices into recordings()).
  const std::vector<size_t>& ForMaterial(const std::string& material) const;
  // One of them, chosen by `draw` (a uniform 64-bit random number).
  size_t Draw(const std::string& material, uint64_t draw) const;

 private:
  std::vector<RecordedImpact> recordings_;
  std::vector<size_t> all_;
  std::map<std::string, std::vector<size_t>> by_material_;
};

// The onset rule on one recording: the first index with |x| > frac × max|x| (0 for silence).
int64_t OnsetIndex(const std::vector<double>& x, double frac);

// Adds `rec` to `out` (mono at `rate_hz`, out[0] at t0_s) with its onset sample at t_onset_s on
// the out clock, scaled by `gain`: band-limited (windowed-sinc) resampling at the exact
// fractional position, so the placement is sub-sample exact and any rate maps to any other.
// Returns the largest |value| added.
double AddRecording(const RecordedImpact& rec, double gain, double t_onset_s, int rate_hz,
                    double t0_s, std::vector<double>* out);

}  // namespace avd::synth
