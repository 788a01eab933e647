// The /events table of a split file (docs/dataset.md): one row per collision. Its layout is
// defined once here, for the writer (build) and the reader alike.
#pragma once

#include <cstdint>

#include "libavd/dataset/h5.h"

namespace avd::dataset {

struct EventRow {
  char sequence[96];
  int32_t event;
  uint8_t truth;
  double t_video_s, t_audio_s;
  int32_t frame_e, frame_s;
  double range_m, depth_m;
  int32_t bbox_x, bbox_y, bbox_w, bbox_h;
  char material[24];
  char object[32];
  double t_hw_s, temperature_c, impact_speed_m_s;
  uint8_t audible;
  double snr_db;
  uint8_t visible;
};

// The HDF5 compound type of EventRow (members by name, strings null-terminated).
h5::Handle EventRowType();

}  // namespace avd::dataset
