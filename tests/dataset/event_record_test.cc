// Every conversion of the one event record, there and back (libavd/dataset/event_record.h).
#include "libavd/dataset/event_record.h"

#include <gtest/gtest.h>

#include <string>

#include "support/test_support.h"

namespace avd::dataset {
namespace {
using nlohmann::json;

EventRecord Sample() {
  EventRecord e;
  e.sequence = "lab.clip_007";
  e.event = 2;
  e.truth = true;
  e.t_video_s = 0.7374999999999999;  // the last bits must survive every conversion
  e.t_audio_s = 0.8120833333333334;
  e.frame_e = 177;
  e.frame_s = 178;
  e.range_m = 25.612345678901234;
  e.depth_m = 24.9;
  e.bbox = cv::Rect(-3, 40, 17, 12);  // partly outside the crop: kept as is
  e.material = "wood";
  e.object = "block_small";
  e.t_hw_s = 0.0373;
  e.temperature_c = 17.5;
  e.impact_speed_m_s = 4.25;
  e.audible = false;
  e.snr_db = -3.5;
  e.visible = true;
  e.mask_label = 3;  // a pasted object of an augmented sequence
  return e;
}

TEST(EventRecord, RowRoundTrip) {
  const EventRecord e = Sample();
  EXPECT_EQ(FromRow(ToRow(e)), e);
  EventRecord none = e;
  none.bbox = cv::Rect();
  const EventRow r = ToRow(none);
  EXPECT_EQ(r.bbox_x, -1);
  EXPECT_EQ(r.bbox_w, -1);
  EXPECT_EQ(FromRow(r), none);
}

TEST(EventRecord, RowCutsLongStringsToFit) {
  EventRecord e = Sample();
  e.object = std::string(40, 'x');
  const EventRecord back = FromRow(ToRow(e));
  EXPECT_EQ(back.object, std::string(31, 'x'));  // 32 bytes with the terminator
}

TEST(EventRecord, JsonRoundTrip) {
  const EventRecord e = Sample();
  const json j = ToJson(e);
  EXPECT_EQ(j["truth"], 1);
  EXPECT_EQ(j["audible"], 0);
  EXPECT_EQ(j["bbox"], json::array({-3, 40, 17, 12}));
  EXPECT_EQ(EventFromJson(j), e);
  // Through text too, as shard manifests are stored.
  EXPECT_EQ(EventFromJson(json::parse(j.dump())), e);
}

TEST(EventRecord, JsonBeforeTheVisibleColumnCountsAsVisible) {
  json j = ToJson(Sample());
  j.erase("visible");
  j.erase("audible");
  j.erase("snr_db");
  j.erase("mask_label");
  const EventRecord e = EventFromJson(j);
  EXPECT_EQ(e.mask_label, 1);
  EXPECT_TRUE(e.visible);
  EXPECT_TRUE(e.audible);
  EXPECT_EQ(e.snr_db, 0.0);
}

TEST(EventRecord, FromSynthTruthMapsTimesAndBox) {
  const json clip = {{"t_hw_s", 0.041}, {"temperature_c", 12.0}};
  const json ev = {{"index", 1},
                   {"t_contact_s", 0.5},
                   {"t_sound_s", 0.58},
                   {"range_m", 27.0},
                   {"depth_m", 26.5},
                   {"frame_e", 120},
                   {"frame_s", 121},
                   {"impact_speed_m_s", 3.0},
                   {"snr_db", 31.0},
                   {"audible", true},
                   {"bbox_e", {110.4, 60.6, 20.0, 10.2}}};
  const EventRecord e = EventFromTruth(ev, clip, {.crop_x = 100, .crop_y = 50, .scale = 0.5});
  EXPECT_TRUE(e.truth);
  EXPECT_EQ(e.event, 1);
  EXPECT_EQ(e.t_video_s, 0.5);
  EXPECT_EQ(e.t_audio_s, 0.58);
  EXPECT_EQ(e.frame_e, 120);
  EXPECT_EQ(e.t_hw_s, 0.041);
  EXPECT_EQ(e.temperature_c, 12.0);
  EXPECT_EQ(e.bbox, cv::Rect(5, 5, 10, 5));  // (110.4-100)/2, (60.6-50)/2, 20/2, 10.2/2 rounded
  json no_box = ev;
  no_box["bbox_e"] = nullptr;
  EXPECT_TRUE(EventFromTruth(no_box, clip, {}).bbox.empty());
}

// The table in a real HDF5 file: written with the compound type, read back with it.
TEST(EventRecord, Hdf5TableRoundTrip) {
  test::TempDir dir;
  const std::vector<EventRow> rows = {ToRow(Sample()), ToRow(EventRecord{})};
  {
    h5::Handle f = h5::CreateFile(dir / "e.h5");
    h5::WriteSmall(f.get(), "events", EventRowType().get(), {rows.size()}, rows.data());
  }
  h5::Handle f = h5::OpenFile(dir / "e.h5");
  h5::Handle ds = h5::OpenDataset(f.get(), "events");
  std::vector<EventRow> back(2);
  h5::ReadAll(ds.get(), EventRowType().get(), back.data());
  EXPECT_EQ(FromRow(back[0]), Sample());
  EXPECT_EQ(FromRow(back[1]), EventRecord{});
}

}  // namespace
}  // namespace avd::dataset
