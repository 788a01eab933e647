// Writes a sequence held in memory into a split file's group in avd-build's layout
// (docs/dataset.md): what `avd-augment --store full` writes for each composed sequence.
#pragma once

#include <hdf5.h>

#include "libavd/dataset/reader.h"

namespace avd::dataset {

// video uint8 [T, H, W, 3] (a chunk per frame), video_pts float64 [T], audio float32 [N] (64K
// chunks), masks uint8 [T, H, W] when s.masks is not empty; deflate `level` (0: stored raw).
// Attributes are the caller's.
void WriteSequenceMedia(hid_t group, const SequenceData& s, int level);

}  // namespace avd::dataset
