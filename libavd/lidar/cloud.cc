#include "libavd/lidar/cloud.h"

#include <pcl/PCLPointCloud2.h>
#include <pcl/console/print.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>
#include <vector>

#include "libavd/core/error.h"
#include "libavd/core/paths.h"
#include "libavd/lidar/lvx.h"

namespace avd::lidar {
namespace {
constexpr const char* kComponent = "lidar.cloud";

// Reads one field of a point as a double, whatever its stored type.
double FieldValue(const pcl::PCLPointCloud2& blob, const pcl::PCLPointField& f, size_t point) {
  const uint8_t* p = blob.data.data() + point * blob.point_step + f.offset;
  switch (f.datatype) {
    case pcl::PCLPointField::INT8:
      return *reinterpret_cast<const int8_t*>(p);
    case pcl::PCLPointField::UINT8:
      return *p;
    case pcl::PCLPointField::INT16: {
      int16_t v;
      std::memcpy(&v, p, 2);
      return v;
    }
    case pcl::PCLPointField::UINT16: {
      uint16_t v;
      std::memcpy(&v, p, 2);
      return v;
    }
    case pcl::PCLPointField::INT32: {
      int32_t v;
      std::memcpy(&v, p, 4);
      return v;
    }
    case pcl::PCLPointField::UINT32: {
      uint32_t v;
      std::memcpy(&v, p, 4);
      return v;
    }
    case pcl::PCLPointField::FLOAT32: {
      float v;
      std::memcpy(&v, p, 4);
      return v;
    }
    case pcl::PCLPointField::FLOAT64: {
      double v;
      std::memcpy(&v, p, 8);
      return v;
    }
    default:
      return 0.0;
  }
}

// PCL's readers trust their input (a junk .pcd crashes PCDReader): check the header first and
// say where it is wrong.
void CheckPcdHeader(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::string line;
  size_t offset = 0;
  int line_no = 0;
  size_t n_fields = 0, n_size = 0, n_type = 0, n_count = 0;
  long long width = -1, height = -1;
  std::string data;
  while (std::getline(in, line)) {
    ++line_no;
    const size_t line_start = offset;
    offset += line.size() + 1;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ls(line);
    std::string key;
    ls >> key;
    std::vector<std::string> vals;
    for (std::string v; ls >> v;) vals.push_back(v);
    auto fail = [&](const std::string& why) {
      throw Error(kComponent,
                  StrCat(path.string(), ": line ", line_no, " (byte ", line_start, "): ", why));
    };
    if (key == "VERSION") continue;
    if (key == "FIELDS")
      n_fields = vals.size();
    else if (key == "SIZE")
      n_size = vals.size();
    else if (key == "TYPE")
      n_type = vals.size();
    else if (key == "COUNT")
      n_count = vals.size();
    else if (key == "WIDTH" || key == "HEIGHT" || key == "POINTS") {
      try {
        const long long v = vals.size() == 1 ? std::stoll(vals[0]) : -1;
        if (v < 0) fail(StrCat(key, " must be one non-negative integer"));
        if (key == "WIDTH") width = v;
        if (key == "HEIGHT") height = v;
      } catch (const std::exception&) {
        fail(StrCat(key, " must be one non-negative integer"));
      }
    } else if (key == "VIEWPOINT") {
      continue;
    } else if (key == "DATA") {
      data = vals.empty() ? "" : vals[0];
      if (data != "ascii" && data != "binary" && data != "binary_compressed") {
        fail("DATA must be ascii, binary or binary_compressed");
      }
      if (n_fields == 0 || n_size != n_fields || n_type != n_fields ||
          (n_count != 0 && n_count != n_fields)) {
        fail("FIELDS, SIZE, TYPE (and COUNT) must be present and list as many entries");
      }
      if (width < 0 || height < 0) fail("WIDTH and HEIGHT must come before DATA");
      return;
    } else {
      fail(StrCat("not a PCD header line ('", key.substr(0, 20), "')"));
    }
  }
  throw Error(kComponent, StrCat(path.string(), ": not a PCD file: no DATA line in its header"));
}

void CheckPlyHeader(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::string line;
  if (!std::getline(in, line) || line.rfind("ply", 0) != 0) {
    throw Error(kComponent,
                StrCat(path.string(), ": byte 0: not a PLY file (it must start with \"ply\")"));
  }
  size_t lines = 0;
  while (std::getline(in, line) && ++lines < 10000) {
    if (line.rfind("end_header", 0) == 0) return;
  }
  throw Error(kComponent, StrCat(path.string(), ": not a PLY file: no end_header"));
}

Cloud::Ptr FromBlob(const pcl::PCLPointCloud2& blob, const std::filesystem::path& path) {
  const pcl::PCLPointField* fx = nullptr;
  const pcl::PCLPointField* fy = nullptr;
  const pcl::PCLPointField* fz = nullptr;
  const pcl::PCLPointField* fi = nullptr;
  for (const auto& f : blob.fields) {
    if (f.name == "x")
      fx = &f;
    else if (f.name == "y")
      fy = &f;
    else if (f.name == "z")
      fz = &f;
    else if (f.name == "intensity" || f.name == "reflectivity")
      fi = &f;
  }
  if (!fx || !fy || !fz)
    throw Error(kComponent, StrCat(path.string(), ": the cloud has no x, y, z fields"));
  auto cloud = std::make_shared<Cloud>();
  const size_t n = static_cast<size_t>(blob.width) * blob.height;
  cloud->reserve(n);
  for (size_t i = 0; i < n; ++i) {
    pcl::PointXYZI p;
    p.x = static_cast<float>(FieldValue(blob, *fx, i));
    p.y = static_cast<float>(FieldValue(blob, *fy, i));
    p.z = static_cast<float>(FieldValue(blob, *fz, i));
    p.intensity = fi ? static_cast<float>(FieldValue(blob, *fi, i)) : 0.0f;
    if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) continue;
    cloud->push_back(p);
  }
  cloud->width = static_cast<uint32_t>(cloud->size());
  cloud->height = 1;
  cloud->is_dense = true;
  return cloud;
}
}  // namespace

Cloud::Ptr ReadPointCloud(const std::filesystem::path& path) {
  std::error_code ec;
  CheckRegularFile(path, kComponent);  // a FIFO would block PCL's reader
  if (std::filesystem::file_size(path, ec) == 0)
    throw Error(kComponent, StrCat(path.string(), ": file is empty (0 bytes)"));
  const std::string ext = LowerExtension(path);
  if (ext == ".lvx" || ext == ".lvx2") {
    const LvxFile lvx = ReadLvx(path);
    auto cloud = std::make_shared<Cloud>();
    cloud->reserve(lvx.points.size());
    for (const LidarPoint& lp : lvx.points) {
      pcl::PointXYZI p;
      p.x = lp.x;
      p.y = lp.y;
      p.z = lp.z;
      p.intensity = lp.reflectivity;
      cloud->push_back(p);
    }
    cloud->width = static_cast<uint32_t>(cloud->size());
    cloud->height = 1;
    return cloud;
  }
  // PCL prints its own complaints to the console; ours name the file instead.
  pcl::console::setVerbosityLevel(pcl::console::L_ALWAYS);
  pcl::PCLPointCloud2 blob;
  int ret = -1;
  if (ext == ".pcd") {
    CheckPcdHeader(path);
    pcl::PCDReader reader;
    ret = reader.read(path.string(), blob);
  } else if (ext == ".ply") {
    CheckPlyHeader(path);
    pcl::PLYReader reader;
    ret = reader.read(path.string(), blob);
  } else {
    throw Error(kComponent, StrCat(path.string(), ": unknown point cloud format '", ext,
                                   "' (use .lvx, .lvx2, .pcd or .ply)"));
  }
  if (ret < 0) {
    throw Error(kComponent, StrCat(path.string(), ": PCL cannot read this ", ext.substr(1),
                                   " file (malformed or truncated)"));
  }
  return FromBlob(blob, path);
}

}  // namespace avd::lidar
