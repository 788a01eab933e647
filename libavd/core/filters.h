// Butterworth filters over audio, run forward (causal: no energy before an onset), shared by the
// onset detector (pipeline) and the synth's audibility rule, which must hear the same band.
#pragma once

#include <vector>

namespace avd {

// Second-order-section Butterworth high-pass at cutoff_hz (order even; 4: 24 dB/octave).
std::vector<double> HighPass(const std::vector<float>& x, int rate_hz, double cutoff_hz,
                             int order = 4);
// The same high-pass at lo_hz followed by a Butterworth low-pass at hi_hz.
std::vector<double> BandPass(const std::vector<float>& x, int rate_hz, double lo_hz, double hi_hz,
                             int order = 4);

}  // namespace avd
