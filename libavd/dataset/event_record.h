// One collision event, in one shape for the whole suite (docs/dataset.md, "events"): the build
// makes it from synthetic truth, writes it as a row of a split file's /events table and as JSON
// in shard manifests; the reader, scoring and augmentation read it back. Its conversions live
// here, next to it, each with a round-trip test (tests/dataset/event_record_test.cc).
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>

#include "libavd/dataset/h5.h"

namespace avd::dataset {

struct EventRecord {
  std::string sequence;            // the sequence id ("session.clip")
  int event = 0;                   // index of the event in its clip (truth order)
  bool truth = false;              // exact synthetic times are known
  double t_video_s = 0;            // T_video: the contact, on the video clock (s)
  double t_audio_s = 0;            // T_audio: the sound's arrival at the microphone (s)
  int frame_e = -1, frame_s = -1;  // I_e, I_s: last frame before and first after the contact
  double range_m = 0;              // camera to contact point
  double depth_m = 0;              // along the optical axis
  cv::Rect bbox;                   // the object at I_e in the sequence's pixels; empty when none
  std::string material, object;
  double t_hw_s = 0;         // the clip's hardware delay (tools' sign: docs/eval.md)
  double temperature_c = 0;  // air temperature (speed of sound)
  double impact_speed_m_s = 0;
  bool audible = true;  // its sound peaks over the noise; inaudible ones are not scored
  double snr_db = 0;    // peak over noise RMS
  bool visible = true;  // the object is inside the (cropped) frames at I_e
  // The value of this event's object in the sequence's masks: 1 in a raw sequence (one object);
  // an augmented sequence labels its base object 1 and each pasted object 2, 3, ...
  int mask_label = 1;

  bool operator==(const EventRecord&) const = default;
};

// The row of the /events table: fixed-size strings (null-terminated, cut to fit) and 0/1 flags.
struct EventRow {
  char sequence[96];
  int32_t event;
  uint8_t truth;
  double t_video_s, t_audio_s;
  int32_t frame_e, frame_s;
  double range_m, depth_m;
  int32_t bbox_x, bbox_y, bbox_w, bbox_h;  // -1 each when there is no box
  char material[24];
  char object[32];
  double t_hw_s, temperature_c, impact_speed_m_s;
  uint8_t audible;
  double snr_db;
  uint8_t visible;
  uint8_t mask_label;
};

// The HDF5 compound type of EventRow (members by name, strings null-terminated).
h5::Handle EventRowType();

EventRow ToRow(const EventRecord& e);
EventRecord FromRow(const EventRow& r);

// JSON with the column names of the table; flags are 0/1 and a missing box is [-1, -1, -1, -1],
// as in shard manifests. FromJson takes `audible`, `visible` (default 1), `snr_db` (default 0)
// and `mask_label` (default 1) as optional, for manifests written before them.
nlohmann::json ToJson(const EventRecord& e);
EventRecord EventFromJson(const nlohmann::json& j);

// An event of avd-synth's truth (`truth.json` clips[].events[], docs/synth.md) in a sequence
// whose pixels are the source's cropped at (crop_x, crop_y) and scaled by `scale`: its times,
// frames, range and depth, the clip's t_hw_s and temperature, and its box mapped to the
// sequence's pixels. `sequence`, material, object and `visible` are the build's to set.
struct PixelMap {
  double crop_x = 0, crop_y = 0, scale = 1;
};
EventRecord EventFromTruth(const nlohmann::json& event, const nlohmann::json& clip,
                           const PixelMap& map);

}  // namespace avd::dataset
