#include "libavd/dataset/sequence_writer.h"

#include "libavd/core/error.h"
#include "libavd/dataset/h5.h"

namespace avd::dataset {
namespace {
// A [T, H, W(, C)] uint8 dataset, a chunk per frame.
void WriteFrames(hid_t group, const char* name, const std::vector<cv::Mat>& frames, int channels,
                 int level) {
  const hsize_t t = frames.size();
  const hsize_t h = t ? static_cast<hsize_t>(frames[0].rows) : 1;
  const hsize_t w = t ? static_cast<hsize_t>(frames[0].cols) : 1;
  std::vector<hsize_t> dims = {t, h, w}, chunk = {1, h, w};
  if (channels > 1) {
    dims.push_back(static_cast<hsize_t>(channels));
    chunk.push_back(static_cast<hsize_t>(channels));
  }
  h5::Handle ds = h5::CreateChunked(group, name, H5T_NATIVE_UINT8, dims, chunk, level);
  for (hsize_t i = 0; i < t; ++i) {
    cv::Mat f = frames[i];
    if (f.rows != static_cast<int>(h) || f.cols != static_cast<int>(w) ||
        f.channels() != channels || f.depth() != CV_8U) {
      throw Error("dataset.writer",
                  StrCat(name, " frame ", i, " is not ", w, "x", h, "x", channels, " uint8"));
    }
    if (!f.isContinuous()) f = f.clone();
    std::vector<hsize_t> offset(dims.size(), 0);
    offset[0] = i;
    h5::WriteChunk(ds.get(), offset, f.data, f.total() * f.elemSize(), level);
  }
}
}  // namespace

void WriteSequenceMedia(hid_t group, const SequenceData& s, int level) {
  WriteFrames(group, "video", s.frames_rgb, 3, level);
  h5::WriteSmall(group, "video_pts", H5T_NATIVE_DOUBLE, {s.pts_s.size()}, s.pts_s.data());
  h5::WriteFloats(group, "audio", s.audio, level);
  if (!s.masks.empty()) WriteFrames(group, "masks", s.masks, 1, level);
}

}  // namespace avd::dataset
