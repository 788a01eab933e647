// An augmented sequence stored as a delta over its base sequence (docs/augment.md, "Layout"):
// the objects pasted into the base's frames (mask-bounded RGBA patches and where they go) and the
// sounds mixed into its audio (samples, offset, gain). At the paper's 10K sequences whole frames
// would not fit a disk (design §5); a delta costs a few percent of them.
//
// The composite rule, written once here and in scripts/avd (Python), so that every consumer sees
// the same pixels and samples a full copy holds:
//   video   out = (base·(255 − α) + rgb·α + 127) / 255      (integer, per channel; α in 0..255)
//   masks   out = label where α ≥ 128                         (later objects over earlier ones)
//   audio   out[offset + i] += float32(gain) · samples[i]     (float32, sounds in order), then
//           out *= float32(audio_scale) when audio_scale ≠ 1  (the mix kept under full scale)
// Objects are composited in their order; a patch that reaches past the frame is cut at its edge.
#pragma once

#include <hdf5.h>

#include <cstdint>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace avd::dataset {

// One pasted object: its patches over frames frame0, frame0 + 1, ... of the sequence.
struct PastedObject {
  int label = 2;              // its value in the composed masks (the base object is 1)
  int frame0 = 0;             // the sequence frame of rgba[0]
  std::vector<cv::Point> xy;  // each patch's top-left in the sequence's pixels
  std::vector<cv::Mat> rgba;  // CV_8UC4, all one size; RGB as the frames, α 0..255
  nlohmann::json attrs = nlohmann::json::object();  // provenance (source, placement), not read
  int frames() const { return static_cast<int>(rgba.size()); }
};

// One sound mixed into the audio.
struct PastedSound {
  int64_t offset = 0;  // the sequence's audio sample that samples[0] is added to (>= 0)
  double gain = 1;     // applied as float32
  std::vector<float> samples;
  nlohmann::json attrs = nlohmann::json::object();
};

struct Delta {
  std::vector<PastedObject> objects;  // composited in this order
  std::vector<PastedSound> sounds;    // mixed in this order
  double audio_scale = 1;             // applied as float32 after the mix, when not 1
};

// The rule above on one frame (CV_8UC3) or mask (CV_8U), frame index `frame` of the sequence.
void ComposeFrame(const Delta& d, int frame, cv::Mat* rgb);
void ComposeMask(const Delta& d, int frame, cv::Mat* mask);
// The rule above on the whole audio; a sound that reaches past its end is cut there.
void ComposeAudio(const Delta& d, std::vector<float>* audio);
// All three on a whole sequence (frames and masks by index; either may be empty): what the
// reader gives for a delta sequence and what --store full writes, so both are one code path.
void ComposeAll(const Delta& d, std::vector<cv::Mat>* frames_rgb, std::vector<cv::Mat>* masks,
                std::vector<float>* audio);

// Writes / reads the delta's datasets in a sequence group:
//   objects/<k>/rgb   uint8 [F, h, w, 3] and objects/<k>/alpha uint8 [F, h, w] (a chunk per
//                     patch, deflate `level`); in memory one CV_8UC4 RGBA patch per frame
//   objects/<k>/xy    int32 [F, 2]       (x, y); attrs label, frame0 and the object's attrs
//   sounds/<k>/samples float32 [L];      attrs offset, gain and the sound's attrs
// <k> is a 3-digit index ("000"): the names sort in the composite order.
void WriteDelta(hid_t group, const Delta& d, int level);
Delta ReadDelta(hid_t group, const std::string& where);

// SHA-256 of what a sequence group stores (video_pts, audio, video, masks: their shapes and their
// chunks' bytes as stored): the identity a delta records of its base and checks on read.
std::string SequenceContentSha256(hid_t group, const std::string& where);

}  // namespace avd::dataset
