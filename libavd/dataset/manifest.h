// A raw session folder (design §4): its manifest validated against schemas/session.schema.json
// before any work, every path resolved inside the folder.
#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace avd::dataset {

struct Extrinsic {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // p_target = R p_lidar + t
  Eigen::Vector3d translation_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d Center() const {
    return -rotation.transpose() * translation_m;
  }  // in the lidar frame
  Eigen::Vector3d Apply(const Eigen::Vector3d& p) const { return rotation * p + translation_m; }
};

struct Intrinsics {
  double fx = 0, fy = 0, cx = 0, cy = 0;
  int width = 0, height = 0;
};

struct AnchorSpec {
  std::string id;
  std::optional<std::filesystem::path> lidar;  // resolved scan path
  std::optional<Eigen::Vector3d> hint_m;
  std::optional<Eigen::Vector3d> position_m;
  Eigen::Vector3d contact_offset_m = Eigen::Vector3d::Zero();
  double min_reflectivity = -1;  // -1: the build's default
};

// One throw of a long recording (session.json clip "takes"): avd-build cuts its window out of
// the recording as a sequence of its own. Object, material and anchor override the clip's.
struct TakeSpec {
  std::string id;
  double t_from_s = 0;  // the first frame's PTS on the recording's video clock
  double t_to_s = 0;    // the last frame's, inclusive
  std::string object, material, anchor;
  std::optional<Eigen::Vector2d> anchor_pixel;
};

struct ClipSpec {
  int index = 0;  // in the manifest
  std::string id;
  std::string path_rel;        // as written
  std::filesystem::path path;  // resolved
  std::string object;
  std::string material;
  std::string anchor;
  double temperature_c = 20.0;
  std::string device_make, device_model;
  std::optional<Intrinsics> camera;
  std::optional<Eigen::Vector2d> anchor_pixel;
  std::optional<Extrinsic> lidar_to_camera;
  std::optional<std::filesystem::path> zed_depth;
  std::string zed_depth_rel;
  std::optional<Eigen::Vector2d> zed_pixel;
  double zed_pfm_unit_m = 1.0;
  std::vector<TakeSpec> takes;  // sorted, none overlapping the next; empty: the clip is one throw
};

struct Session {
  std::filesystem::path dir;
  std::string name;
  nlohmann::json manifest;
  std::string manifest_sha256;
  std::vector<std::string> materials;
  std::optional<Extrinsic> lidar_to_camera;
  std::optional<Extrinsic> lidar_to_zed;
  std::vector<AnchorSpec> anchors;
  std::vector<ClipSpec> clips;
  std::optional<nlohmann::json> truth;  // truth.json of a synthetic session
  std::string truth_sha256;
  std::optional<std::filesystem::path> truth_path;
};

const std::vector<std::string>& DefaultMaterials();

// Loads DIR/session.json. Every problem (schema, unknown material or anchor, duplicate ids, a
// path outside the folder) is an Error naming the file, the JSON path and the reason.
Session LoadSession(const std::filesystem::path& dir);

// A synthetic clip's per-frame masks (truth/<clip>_masks.json): validated against
// schemas/masks.schema.json, and every mask's runs checked to cover exactly its size. Errors name
// the file and the JSON path ("frames/12/rle/counts").
nlohmann::json LoadMasks(const std::filesystem::path& path);

// The calibration key of a sequence's device ("make model", from its attributes
// device_make / device_model; empty when it has neither).
std::string DeviceOf(const nlohmann::json& sequence_attrs);

}  // namespace avd::dataset
