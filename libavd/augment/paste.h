// The cut and the paste of one object and its sounds (docs/augment.md): pure functions on frames,
// masks and samples, so that each is tested on its own.
#pragma once

#include <cstdint>
#include <map>
#include <opencv2/core.hpp>
#include <vector>

#include "libavd/dataset/delta.h"

namespace avd::augment {

// Where a pasted object goes: every source frame i lands on sequence frame i + shift_frames, and
// a source pixel p on center + offset + scale·(p − center) (center: the object's box centre at its
// first contact).
struct Placement {
  int shift_frames = 0;
  cv::Point2d offset_px;
  double scale = 1;
  cv::Point2d center_px;
  cv::Point2d Map(cv::Point2d p) const { return center_px + offset_px + scale * (p - center_px); }
};

// The object's patches: for each source frame whose mask is not empty (and whose target frame
// lies in [0, frames_out)), the mask-bounded crop of its pixels with alpha (255 inside the mask,
// 0 outside, the pixels outside zeroed: nothing of the source's background travels), feathered
// over `feather_px` inside the mask when > 0, scaled by the placement (bilinear; a hard mask is
// thresholded again at 128 so it stays hard). All patches of the object share one size.
dataset::PastedObject CutObject(const std::map<int, cv::Mat>& frames_rgb,
                                const std::map<int, cv::Mat>& masks, const Placement& where,
                                int frames_out, int feather_px, int label);

// The samples of one impact: from `fade_in` samples before `onset` to its decay (the 5 ms RMS
// envelope back under decay_ratio × the RMS of the 45 ms before the onset), at least min_len and
// at most max_len samples after the onset, never past `limit` (the next impact's cut, or the end);
// faded in and out with raised-cosine ramps (the onset itself is at full gain).
struct SoundCut {
  int64_t first = 0;  // the source sample of samples[0]
  std::vector<float> samples;
};
SoundCut CutImpactSound(const std::vector<float>& audio, int64_t onset, int64_t limit, int rate,
                        double fade_in_s, double fade_out_s, double min_s, double max_s,
                        double decay_ratio);

// x delayed by `frac` of a sample (0 <= frac < 1) with a Blackman-windowed sinc of 2·half_taps
// taps: y[m] = x(m − half_taps − frac), m in [0, x.size() + 2·half_taps). So y[0] belongs
// half_taps samples before where x[0] would go.
std::vector<float> FractionalDelay(const std::vector<float>& x, double frac, int half_taps = 16);

// `cut` placed at fractional sample position `position` of a sequence's audio of `samples`
// samples: whole-sample positions are copied exactly, others delayed by FractionalDelay; what
// falls outside [0, samples) is cut off.
dataset::PastedSound PlaceSound(const SoundCut& cut, double position, int64_t samples);

}  // namespace avd::augment
