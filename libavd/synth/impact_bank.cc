#include "libavd/synth/impact_bank.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "libavd/core/error.h"
#include "libavd/core/hash.h"
#include "libavd/media/sound_file.h"
#include "libavd/synth/catalogue.h"

namespace avd::synth {
namespace fs = std::filesystem;

namespace {
constexpr const char* kComponent = "synth.impacts";

// The resampling kernel: a Kaiser-windowed sinc, kKernelHalf input samples each side, tabulated
// at kKernelPhases points per sample (linear between them: under 1e-5 of the peak off).
constexpr int kKernelHalf = 24;
constexpr int kKernelPhases = 512;
constexpr double kKaiserBeta = 8.6;  // side lobes ~ -90 dB
// The pass band ends this share of the lower Nyquist frequency below it (the window's skirt).
constexpr double kPassShare = 0.94;

double BesselI0(double x) {
  double sum = 1, term = 1;
  for (int k = 1; k < 40; ++k) {
    term *= (x / (2 * k)) * (x / (2 * k));
    sum += term;
    if (term < 1e-17 * sum) break;
  }
  return sum;
}

// g[j] = the low-pass kernel at x = j / kKernelPhases, x in units of the lower rate's sample
// period: kPassShare·sinc(kPassShare·x) (sinc(x) = sin(πx)/(πx)) under a Kaiser window over
// |x| <= kKernelHalf. Down-sampling by r stretches it r times in input samples.
const std::vector<double>& Kernel() {
  static const std::vector<double> g = [] {
    std::vector<double> k(static_cast<size_t>(kKernelHalf * kKernelPhases) + 2, 0.0);
    const double i0b = BesselI0(kKaiserBeta);
    for (size_t j = 0; j < k.size(); ++j) {
      const double x = static_cast<double>(j) / kKernelPhases;
      const double r = std::min(1.0, x / kKernelHalf);
      const double w = BesselI0(kKaiserBeta * std::sqrt(1 - r * r)) / i0b;
      const double px = std::numbers::pi * kPassShare * x;
      k[j] = kPassShare * (j == 0 ? 1.0 : std::sin(px) / px) * w;
    }
    return k;
  }();
  return g;
}

bool IsSoundFile(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext == ".flac" || ext == ".wav";
}

RecordedImpact ReadRecording(const fs::path& path, double onset_frac) {
  const media::AudioBuffer a = media::ReadSoundFile(path);
  RecordedImpact r;
  r.name = path.filename().string();
  r.sha256 = Sha256File(path);
  r.rate_hz = a.sample_rate_hz;
  const int64_t frames = a.frames();
  r.samples.assign(static_cast<size_t>(frames), 0.0);
  for (int64_t i = 0; i < frames; ++i) {
    double s = 0;
    for (int c = 0; c < a.channels; ++c) s += a.samples[static_cast<size_t>(i * a.channels + c)];
    r.samples[static_cast<size_t>(i)] = s / a.channels;
  }
  for (double v : r.samples) r.peak = std::max(r.peak, std::abs(v));
  if (!(r.peak > 1e-6) || frames < 16) {
    throw Error(kComponent, StrCat(path.string(), ": silent or too short to be an impact (", frames,
                                   " samples, peak ", r.peak, ")"));
  }
  r.onset_index = OnsetIndex(r.samples, onset_frac);
  r.onset_s = static_cast<double>(r.onset_index) / r.rate_hz;
  return r;
}
}  // namespace

void ImpactBankOptions::Check() const {
  CheckOption(!dir.empty(), kComponent, "the impacts folder is empty");
  CheckOption(std::isfinite(onset_frac) && onset_frac > 0 && onset_frac < 1, kComponent,
              "onset_frac must lie in (0, 1)");
  for (const auto& [material, files] : by_material) {
    MaterialByName(material);  // throws for an unknown material
    CheckOption(!files.empty(), kComponent, StrCat("the map gives ", material, " no file"));
  }
}

int64_t OnsetIndex(const std::vector<double>& x, double frac) {
  double peak = 0;
  for (double v : x) peak = std::max(peak, std::abs(v));
  for (size_t i = 0; i < x.size(); ++i) {
    if (std::abs(x[i]) > frac * peak) return static_cast<int64_t>(i);
  }
  return 0;
}

ImpactBank ImpactBank::Load(const ImpactBankOptions& o) {
  o.Check();
  std::error_code ec;
  if (!fs::is_directory(o.dir, ec)) {
    throw Error(kComponent, StrCat(o.dir.string(), ": not a folder of impact recordings"));
  }
  std::vector<fs::path> files;
  for (const fs::directory_entry& e : fs::directory_iterator(o.dir)) {
    if (e.is_regular_file() && IsSoundFile(e.path())) files.push_back(e.path());
  }
  std::sort(files.begin(), files.end());  // the draw order does not depend on the file system
  if (files.empty()) {
    throw Error(kComponent, StrCat(o.dir.string(), ": no .flac or .wav file in it"));
  }
  ImpactBank bank;
  for (const fs::path& f : files) {
    bank.all_.push_back(bank.recordings_.size());
    bank.recordings_.push_back(ReadRecording(f, o.onset_frac));
  }
  for (const auto& [material, names] : o.by_material) {
    std::vector<size_t>& ids = bank.by_material_[material];
    for (const std::string& n : names) {
      auto it = std::find_if(bank.recordings_.begin(), bank.recordings_.end(),
                             [&](const RecordedImpact& r) { return r.name == n; });
      if (it == bank.recordings_.end()) {
        throw Error(kComponent, StrCat("the map gives ", material, " '", n, "', which is not in ",
                                       o.dir.string()));
      }
      ids.push_back(static_cast<size_t>(it - bank.recordings_.begin()));
    }
  }
  return bank;
}

const std::vector<size_t>& ImpactBank::ForMaterial(const std::string& material) const {
  auto it = by_material_.find(material);
  return it != by_material_.end() ? it->second : all_;
}

size_t ImpactBank::Draw(const std::string& material, uint64_t draw) const {
  const std::vector<size_t>& ids = ForMaterial(material);
  return ids[static_cast<size_t>(draw % ids.size())];
}

double AddRecording(const RecordedImpact& rec, double gain, double t_onset_s, int rate_hz,
                    double t0_s, std::vector<double>* out) {
  // Output sample i sits at input position u(i) = onset + (t0 + i/rate - t_onset)·rate_in, and
  // is the band-limited value there: sum_k x[k]·s·g(s·(u - k)), s = min(1, rate_out / rate_in).
  const std::vector<double>& g = Kernel();
  const double ratio = static_cast<double>(rec.rate_hz) / rate_hz;  // input samples per output
  const double s = std::min(1.0, 1.0 / ratio);
  const double half = kKernelHalf / s;  // the kernel's reach in input samples
  const double u0 = static_cast<double>(rec.onset_index) + (t0_s - t_onset_s) * rec.rate_hz;
  const auto n_in = static_cast<int64_t>(rec.samples.size());
  const auto n_out = static_cast<int64_t>(out->size());
  const auto i_first = std::max<int64_t>(0, static_cast<int64_t>(std::ceil((-half - u0) / ratio)));
  const auto i_last = std::min<int64_t>(
      n_out - 1, static_cast<int64_t>(std::floor((static_cast<double>(n_in) + half - u0) / ratio)));
  double peak = 0;
  for (int64_t i = i_first; i <= i_last; ++i) {
    const double u = u0 + static_cast<double>(i) * ratio;
    const auto k_lo = std::max<int64_t>(0, static_cast<int64_t>(std::ceil(u - half)));
    const auto k_hi = std::min<int64_t>(n_in - 1, static_cast<int64_t>(std::floor(u + half)));
    double v = 0;
    for (int64_t k = k_lo; k <= k_hi; ++k) {
      const double pos = std::abs(u - static_cast<double>(k)) * s * kKernelPhases;
      const auto j = static_cast<size_t>(pos);
      if (j + 1 >= g.size()) continue;
      const double f = pos - static_cast<double>(j);
      v += rec.samples[static_cast<size_t>(k)] * (g[j] + f * (g[j + 1] - g[j]));
    }
    v *= gain * s;
    (*out)[static_cast<size_t>(i)] += v;
    peak = std::max(peak, std::abs(v));
  }
  return peak;
}

}  // namespace avd::synth
