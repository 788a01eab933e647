#include "libavd/dataset/events_table.h"

namespace avd::dataset {

h5::Handle EventRowType() {
  h5::Handle t(H5Tcreate(H5T_COMPOUND, sizeof(EventRow)));
  auto str = [](size_t n) {
    hid_t s = H5Tcopy(H5T_C_S1);
    H5Tset_size(s, n);
    H5Tset_strpad(s, H5T_STR_NULLTERM);
    return h5::Handle(s);
  };
  const h5::Handle s96 = str(96), s24 = str(24), s32 = str(32);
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
  return t;
}

}  // namespace avd::dataset
