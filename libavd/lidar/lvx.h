// Livox LVX files: v1.0, v1.1 (Livox Viewer; Mid-40/70, Tele-15, Horizon, Avia) and LVX2
// (Livox Viewer 2; Mid-360, HAP). Layout facts in shared/docs/formats.md. Every malformed file
// is an Error naming the file and the byte offset.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace avd::lidar {

struct LidarPoint {
  float x = 0, y = 0, z = 0;  // metres, in the lidar's frame (x forward, y left, z up)
  uint8_t reflectivity = 0;
  uint8_t tag = 0;
  uint8_t return_index = 0;   // 0 for single return; 0/1/2 for dual/triple return
  uint64_t timestamp_ns = 0;  // of the point's package
};

struct LvxDevice {
  std::string lidar_sn;
  std::string hub_sn;
  uint8_t index = 0;
  uint8_t type =
      6;  // 0 hub, 1 Mid-40/100, 2 Tele-15, 3 Horizon, 6 Mid-70, 7 Avia; LVX2: 9 Mid-360, 10 HAP
  uint32_t lidar_id = 0;  // LVX2 only
  bool extrinsic_enable = false;
  float roll_deg = 0, pitch_deg = 0, yaw_deg = 0;
  float x_m = 0, y_m = 0, z_m = 0;
};

enum class LvxVersion { kV1_0, kV1_1, kV2 };

struct LvxFile {
  LvxVersion version = LvxVersion::kV1_1;
  uint32_t frame_duration_ms = 50;
  std::vector<LvxDevice> devices;
  std::vector<LidarPoint> points;
  int64_t frames = 0;
  int64_t packages = 0;
  int64_t imu_packages = 0;     // data type 6, skipped
  int64_t zero_points = 0;      // (0,0,0) "no return" points, dropped unless kept
  std::vector<int> data_types;  // the point data types seen, in first-seen order
};

struct LvxReadOptions {
  bool keep_zero_points = false;
};

LvxFile ReadLvx(const std::filesystem::path& path, const LvxReadOptions& options = {});

struct LvxWriteOptions {
  LvxVersion version = LvxVersion::kV1_1;
  // v1.x: 0 cartesian, 1 spherical, 2 extended cartesian (Mid-70 default), 3 extended
  // spherical, 4 dual cartesian, 5 dual spherical, 7 triple cartesian, 8 triple spherical.
  // v1.0 writes its float cartesian points (type 0). LVX2: 1 (mm) or 2 (cm).
  int data_type = 2;
  uint32_t frame_duration_ms = 50;
  uint8_t timestamp_type = 0;  // 0 no sync, 1 PTP, 4 PPS: u64 ns
  void Check() const;
};

// Writes `points` (ordered by timestamp; multi-return types take consecutive points as the
// returns of one firing) from device 0 of `devices` into frames of frame_duration_ms, through
// a temporary file renamed into place.
void WriteLvx(const std::filesystem::path& path, const std::vector<LvxDevice>& devices,
              const std::vector<LidarPoint>& points, const LvxWriteOptions& options = {});

// Points per package and bytes per point of a v1.x data type (0 for unknown types).
int LvxPointsPerPackage(int data_type);
int LvxBytesPerPoint(int data_type);

}  // namespace avd::lidar
