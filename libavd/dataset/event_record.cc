#include "libavd/dataset/event_record.h"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace avd::dataset {

h5::Handle EventRowType() {
  h5::Handle t(H5Tcreate(H5T_COMPOUND, sizeof(EventRow)));
  const h5::Handle s96 = h5::FixedString(96), s24 = h5::FixedString(24), s32 = h5::FixedString(32);
  H5Tinsert(t.get(), "sequence", HOFFSET(EventRow, sequence), s96.get());
  H5Tinsert(t.get(), "event", HOFFSET(EventRow, event), H5T_NATIVE_INT32);
  H5Tinsert(t.get(), "truth", HOFFSET(EventRow, truth), H5T_NATIVE_UINT8);
  H5Tinsert(t.get(), "t_video_s", HOFFSET(EventRow, t_video_s), H5T_NATIVE_DOUBLE);
  H5Tinsert(t.get(), "t_audio_s", HOFFSET(EventRow, t_audio_s), H5T_NATIVE_DOUBLE);
  H5Tinsert(t.get(), "frame_e", HOFFSET(EventRow, frame_e), H5T_NATIVE_INT32);
  H5Tinsert(t.get(), "frame_s", HOFFSET(EventRow, frame_s), H5T_NATIVE_INT32);
  H5Tinsert(t.get(), "range_m", HOFFSET(EventRow, range_m), H5T_NATIVE_DOUBLE);
  H5Tinsert(t.get(), "depth_m", HOFFSET(EventRow, depth_m), H5T_NATIVE_DOUBLE);
  H5Tinsert(t.get(), "bbox_x", HOFFSET(EventRow, bbox_x), H5T_NATIVE_INT32);
  H5Tinsert(t.get(), "bbox_y", HOFFSET(EventRow, bbox_y), H5T_NATIVE_INT32);
  H5Tinsert(t.get(), "bbox_w", HOFFSET(EventRow, bbox_w), H5T_NATIVE_INT32);
  H5Tinsert(t.get(), "bbox_h", HOFFSET(EventRow, bbox_h), H5T_NATIVE_INT32);
  H5Tinsert(t.get(), "material", HOFFSET(EventRow, material), s24.get());
  H5Tinsert(t.get(), "object", HOFFSET(EventRow, object), s32.get());
  H5Tinsert(t.get(), "t_hw_s", HOFFSET(EventRow, t_hw_s), H5T_NATIVE_DOUBLE);
  H5Tinsert(t.get(), "temperature_c", HOFFSET(EventRow, temperature_c), H5T_NATIVE_DOUBLE);
  H5Tinsert(t.get(), "impact_speed_m_s", HOFFSET(EventRow, impact_speed_m_s), H5T_NATIVE_DOUBLE);
  H5Tinsert(t.get(), "audible", HOFFSET(EventRow, audible), H5T_NATIVE_UINT8);
  H5Tinsert(t.get(), "visible", HOFFSET(EventRow, visible), H5T_NATIVE_UINT8);
  H5Tinsert(t.get(), "snr_db", HOFFSET(EventRow, snr_db), H5T_NATIVE_DOUBLE);
  H5Tinsert(t.get(), "mask_label", HOFFSET(EventRow, mask_label), H5T_NATIVE_UINT8);
  return t;
}

namespace {
using nlohmann::json;

void CopyStr(char* dst, size_t n, const std::string& s) {
  std::memset(dst, 0, n);
  std::copy_n(s.data(), std::min(n - 1, s.size()), dst);  // dst[n - 1] stays 0
}

std::string FromStr(const char* s, size_t n) { return std::string(s, strnlen(s, n)); }
}  // namespace

EventRow ToRow(const EventRecord& e) {
  EventRow r{};
  CopyStr(r.sequence, sizeof(r.sequence), e.sequence);
  r.event = e.event;
  r.truth = e.truth ? 1 : 0;
  r.t_video_s = e.t_video_s;
  r.t_audio_s = e.t_audio_s;
  r.frame_e = e.frame_e;
  r.frame_s = e.frame_s;
  r.range_m = e.range_m;
  r.depth_m = e.depth_m;
  const bool box = !e.bbox.empty();
  r.bbox_x = box ? e.bbox.x : -1;
  r.bbox_y = box ? e.bbox.y : -1;
  r.bbox_w = box ? e.bbox.width : -1;
  r.bbox_h = box ? e.bbox.height : -1;
  CopyStr(r.material, sizeof(r.material), e.material);
  CopyStr(r.object, sizeof(r.object), e.object);
  r.t_hw_s = e.t_hw_s;
  r.temperature_c = e.temperature_c;
  r.impact_speed_m_s = e.impact_speed_m_s;
  r.audible = e.audible ? 1 : 0;
  r.snr_db = e.snr_db;
  r.visible = e.visible ? 1 : 0;
  r.mask_label = static_cast<uint8_t>(std::clamp(e.mask_label, 0, 255));
  return r;
}

EventRecord FromRow(const EventRow& r) {
  EventRecord e;
  e.sequence = FromStr(r.sequence, sizeof(r.sequence));
  e.event = r.event;
  e.truth = r.truth != 0;
  e.t_video_s = r.t_video_s;
  e.t_audio_s = r.t_audio_s;
  e.frame_e = r.frame_e;
  e.frame_s = r.frame_s;
  e.range_m = r.range_m;
  e.depth_m = r.depth_m;
  if (r.bbox_w > 0 && r.bbox_h > 0) e.bbox = cv::Rect(r.bbox_x, r.bbox_y, r.bbox_w, r.bbox_h);
  e.material = FromStr(r.material, sizeof(r.material));
  e.object = FromStr(r.object, sizeof(r.object));
  e.t_hw_s = r.t_hw_s;
  e.temperature_c = r.temperature_c;
  e.impact_speed_m_s = r.impact_speed_m_s;
  e.audible = r.audible != 0;
  e.snr_db = r.snr_db;
  e.visible = r.visible != 0;
  e.mask_label = r.mask_label;
  return e;
}

json ToJson(const EventRecord& e) {
  const bool box = !e.bbox.empty();
  return {{"sequence", e.sequence},
          {"event", e.event},
          {"truth", e.truth ? 1 : 0},
          {"t_video_s", e.t_video_s},
          {"t_audio_s", e.t_audio_s},
          {"frame_e", e.frame_e},
          {"frame_s", e.frame_s},
          {"range_m", e.range_m},
          {"depth_m", e.depth_m},
          {"bbox", box ? json::array({e.bbox.x, e.bbox.y, e.bbox.width, e.bbox.height})
                       : json::array({-1, -1, -1, -1})},
          {"material", e.material},
          {"object", e.object},
          {"t_hw_s", e.t_hw_s},
          {"temperature_c", e.temperature_c},
          {"impact_speed_m_s", e.impact_speed_m_s},
          {"audible", e.audible ? 1 : 0},
          {"snr_db", e.snr_db},
          {"visible", e.visible ? 1 : 0},
          {"mask_label", e.mask_label}};
}

EventRecord EventFromJson(const json& j) {
  EventRecord e;
  e.sequence = j.at("sequence").get<std::string>();
  e.event = j.at("event").get<int>();
  e.truth = j.at("truth").get<int>() != 0;
  e.t_video_s = j.at("t_video_s").get<double>();
  e.t_audio_s = j.at("t_audio_s").get<double>();
  e.frame_e = j.at("frame_e").get<int>();
  e.frame_s = j.at("frame_s").get<int>();
  e.range_m = j.at("range_m").get<double>();
  e.depth_m = j.at("depth_m").get<double>();
  const json& b = j.at("bbox");
  const cv::Rect box(b.at(0).get<int>(), b.at(1).get<int>(), b.at(2).get<int>(),
                     b.at(3).get<int>());
  if (box.width > 0 && box.height > 0) e.bbox = box;
  e.material = j.at("material").get<std::string>();
  e.object = j.at("object").get<std::string>();
  e.t_hw_s = j.at("t_hw_s").get<double>();
  e.temperature_c = j.at("temperature_c").get<double>();
  e.impact_speed_m_s = j.at("impact_speed_m_s").get<double>();
  e.audible = j.value("audible", 1) != 0;
  e.snr_db = j.value("snr_db", 0.0);
  e.visible = j.value("visible", 1) != 0;
  e.mask_label = j.value("mask_label", 1);
  return e;
}

EventRecord EventFromTruth(const json& event, const json& clip, const PixelMap& map) {
  EventRecord e;
  e.event = event.at("index").get<int>();
  e.truth = true;
  e.t_video_s = event.at("t_contact_s").get<double>();
  e.t_audio_s = event.at("t_sound_s").get<double>();
  e.frame_e = event.at("frame_e").get<int>();
  e.frame_s = event.at("frame_s").get<int>();
  e.range_m = event.at("range_m").get<double>();
  e.depth_m = event.at("depth_m").get<double>();
  e.t_hw_s = clip.at("t_hw_s").get<double>();
  e.temperature_c = clip.at("temperature_c").get<double>();
  e.impact_speed_m_s = event.value("impact_speed_m_s", 0.0);
  e.audible = event.value("audible", true);
  e.snr_db = event.value("snr_db", 0.0);
  if (event.contains("bbox_e") && event["bbox_e"].is_array()) {
    const json& b = event["bbox_e"];
    auto px = [](double v) { return static_cast<int>(std::lround(v)); };
    const cv::Rect box(px((b.at(0).get<double>() - map.crop_x) * map.scale),
                       px((b.at(1).get<double>() - map.crop_y) * map.scale),
                       px(b.at(2).get<double>() * map.scale),
                       px(b.at(3).get<double>() * map.scale));
    if (box.width > 0 && box.height > 0) e.bbox = box;
  }
  return e;
}

}  // namespace avd::dataset
