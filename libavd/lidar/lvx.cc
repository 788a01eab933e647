#include "libavd/lidar/lvx.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <numbers>

#include "libavd/core/error.h"
#include "libavd/core/paths.h"

namespace avd::lidar {
namespace {
constexpr const char* kComponent = "lidar.lvx";
constexpr uint32_t kMagic = 0xAC0EA767;
constexpr size_t kPublicHeader = 24;
constexpr double kDegPerUnit = 0.01;  // spherical angles are in 0.01 degree
constexpr double kPi = std::numbers::pi;

// Little-endian reads with bounds checks that name the byte offset.
class Reader {
 public:
  Reader(const std::string& data, std::string file) : data_(data), file_(std::move(file)) {}
  size_t size() const { return data_.size(); }
  void Need(size_t offset, size_t n, const char* what) const {
    if (offset + n > data_.size()) {
      throw Error(kComponent, StrCat(file_, ": truncated at byte ", offset, ": ", what, " needs ",
                                     n, " bytes, the file has ",
                                     data_.size() - std::min(offset, data_.size()), " left"));
    }
  }
  template <typename T>
  T Get(size_t offset) const {
    T v;
    std::memcpy(&v, data_.data() + offset, sizeof(T));  // x86-64 and ARM are little-endian
    return v;
  }
  std::string Str(size_t offset, size_t n) const {
    std::string s(data_.data() + offset, n);
    s.erase(std::find(s.begin(), s.end(), '\0'), s.end());
    return s;
  }
  [[noreturn]] void Fail(size_t offset, const std::string& why) const {
    throw Error(kComponent, StrCat(file_, ": byte ", offset, ": ", why));
  }

 private:
  const std::string& data_;
  std::string file_;
};

class Writer {
 public:
  template <typename T>
  void Put(T v) {
    const auto* p = reinterpret_cast<const char*>(&v);
    buf_.append(p, sizeof(T));
  }
  void Str(const std::string& s, size_t n) {
    std::string f = s.substr(0, n);
    f.resize(n, '\0');
    buf_ += f;
  }
  size_t size() const { return buf_.size(); }
  template <typename T>
  void PutAt(size_t offset, T v) {
    std::memcpy(buf_.data() + offset, &v, sizeof(T));
  }
  const std::string& data() const { return buf_; }

 private:
  std::string buf_;
};

int ReturnsOf(int data_type) {
  switch (data_type) {
    case 4:
    case 5:
      return 2;
    case 7:
    case 8:
      return 3;
    default:
      return 1;
  }
}

LidarPoint FromSpherical(uint32_t depth_mm, uint16_t theta, uint16_t phi, uint8_t refl,
                         uint8_t tag) {
  const double r = depth_mm / 1000.0;
  const double th = theta * kDegPerUnit * kPi / 180.0;
  const double ph = phi * kDegPerUnit * kPi / 180.0;
  LidarPoint p;
  p.x = static_cast<float>(r * std::sin(th) * std::cos(ph));
  p.y = static_cast<float>(r * std::sin(th) * std::sin(ph));
  p.z = static_cast<float>(r * std::cos(th));
  p.reflectivity = refl;
  p.tag = tag;
  return p;
}

void ToSpherical(const LidarPoint& p, uint32_t* depth_mm, uint16_t* theta, uint16_t* phi) {
  const double r = std::sqrt(double(p.x) * p.x + double(p.y) * p.y + double(p.z) * p.z);
  *depth_mm = static_cast<uint32_t>(std::llround(r * 1000.0));
  const double th = r > 0 ? std::acos(std::clamp(p.z / r, -1.0, 1.0)) : 0.0;
  double ph = std::atan2(double(p.y), double(p.x));
  if (ph < 0) ph += 2 * kPi;
  *theta = static_cast<uint16_t>(std::lround(th * 180.0 / kPi / kDegPerUnit));
  *phi = static_cast<uint16_t>(std::lround(ph * 180.0 / kPi / kDegPerUnit) % 36000);
}

int32_t Mm(float m) { return static_cast<int32_t>(std::lround(double(m) * 1000.0)); }
int16_t Cm(float m) {
  return static_cast<int16_t>(std::clamp<long>(std::lround(double(m) * 100.0), -32768, 32767));
}
}  // namespace

int LvxPointsPerPackage(int t) {
  switch (t) {
    case 0:
    case 1:
      return 100;
    case 2:
    case 3:
      return 96;
    case 4:
    case 5:
      return 48;
    case 6:
      return 1;
    case 7:
    case 8:
      return 30;
    default:
      return 0;
  }
}

int LvxBytesPerPoint(int t) {
  switch (t) {
    case 0:
      return 13;
    case 1:
      return 9;
    case 2:
      return 14;
    case 3:
      return 10;
    case 4:
      return 28;
    case 5:
      return 16;
    case 6:
      return 24;
    case 7:
      return 42;
    case 8:
      return 22;
    default:
      return 0;
  }
}

void LvxWriteOptions::Check() const {
  if (version == LvxVersion::kV2) {
    CheckOption(data_type == 1 || data_type == 2, kComponent,
                "LVX2 data_type must be 1 (mm) or 2 (cm)");
  } else if (version == LvxVersion::kV1_1) {
    CheckOption(LvxPointsPerPackage(data_type) > 0 && data_type != 6, kComponent,
                "LVX v1.1 data_type must be one of 0, 1, 2, 3, 4, 5, 7, 8");
  }
  CheckOption(frame_duration_ms > 0, kComponent, "frame_duration_ms must be > 0");
}

LvxFile ReadLvx(const std::filesystem::path& path, const LvxReadOptions& options) {
  std::string bytes;
  try {
    bytes = ReadFile(path);
  } catch (const Error& e) {
    throw Error(kComponent, e.message());
  }
  const Reader r(bytes, path.string());
  LvxFile out;
  r.Need(0, kPublicHeader, "the public header");
  if (std::memcmp(bytes.data(), "livox_tech", 10) != 0) {
    r.Fail(0, "not an LVX file (signature is not \"livox_tech\")");
  }
  const uint8_t v0 = r.Get<uint8_t>(16), v1 = r.Get<uint8_t>(17);
  const uint32_t magic = r.Get<uint32_t>(20);
  if (magic != kMagic)
    r.Fail(20, StrCat("bad magic 0x", std::hex, magic, " (expected 0xac0ea767)"));
  if (v0 == 1 && v1 == 1)
    out.version = LvxVersion::kV1_1;
  else if (v0 == 1 && v1 == 0)
    out.version = LvxVersion::kV1_0;
  else if (v0 == 2 && v1 == 0)
    out.version = LvxVersion::kV2;
  else
    r.Fail(16, StrCat("unknown LVX version ", int(v0), ".", int(v1), ".", int(r.Get<uint8_t>(18)),
                      ".", int(r.Get<uint8_t>(19))));

  size_t off = kPublicHeader;
  uint8_t device_count = 0;
  if (out.version == LvxVersion::kV1_0) {
    r.Need(off, 1, "the private header");
    device_count = r.Get<uint8_t>(off);
    off += 1;
  } else {
    r.Need(off, 5, "the private header");
    out.frame_duration_ms = r.Get<uint32_t>(off);
    device_count = r.Get<uint8_t>(off + 4);
    off += 5;
  }
  const size_t dev_size = out.version == LvxVersion::kV1_0   ? 58
                          : out.version == LvxVersion::kV1_1 ? 59
                                                             : 63;
  for (int i = 0; i < device_count; ++i) {
    r.Need(off, dev_size, StrCat("device info ", i).c_str());
    LvxDevice d;
    d.lidar_sn = r.Str(off, 16);
    d.hub_sn = r.Str(off + 16, 16);
    size_t p = off + 32;
    if (out.version == LvxVersion::kV2) {
      d.lidar_id = r.Get<uint32_t>(p);
      p += 4;
      p += 1;  // lidar_type
      d.type = r.Get<uint8_t>(p++);
      d.index = static_cast<uint8_t>(i);
    } else {
      d.index = r.Get<uint8_t>(p++);
      d.type = r.Get<uint8_t>(p++);
    }
    if (out.version != LvxVersion::kV1_0) d.extrinsic_enable = r.Get<uint8_t>(p++) != 0;
    d.roll_deg = r.Get<float>(p);
    d.pitch_deg = r.Get<float>(p + 4);
    d.yaw_deg = r.Get<float>(p + 8);
    d.x_m = r.Get<float>(p + 12);
    d.y_m = r.Get<float>(p + 16);
    d.z_m = r.Get<float>(p + 20);
    out.devices.push_back(d);
    off += dev_size;
  }

  const size_t frame_header = out.version == LvxVersion::kV1_0 ? 32 : 24;
  const size_t package_header = out.version == LvxVersion::kV2 ? 27 : 19;
  int64_t expected_index = 0;
  while (off < r.size()) {
    r.Need(off, frame_header, StrCat("frame ", expected_index, "'s header").c_str());
    const uint64_t current = r.Get<uint64_t>(off);
    const uint64_t next = r.Get<uint64_t>(off + 8);
    if (current != off) {
      r.Fail(off, StrCat("frame ", expected_index, ": current_offset ", current,
                         " is not where the frame lies"));
    }
    if (next <= current) {
      r.Fail(off, StrCat("frame ", expected_index, ": next_offset ", next,
                         " before current_offset ", current));
    }
    if (next > r.size()) {
      r.Fail(off, StrCat("frame ", expected_index, ": next_offset ", next,
                         " past the end of the file (", r.size(), " bytes)"));
    }
    size_t p = off + frame_header;
    while (p < next) {
      r.Need(p, package_header, "a package header");
      int data_type = 0;
      uint64_t ts = 0;
      size_t n_points = 0;
      size_t point_bytes = 0;
      if (out.version == LvxVersion::kV2) {
        std::memcpy(&ts, bytes.data() + p + 7, 8);
        data_type = r.Get<uint8_t>(p + 17);
        const uint32_t length = r.Get<uint32_t>(p + 18);
        point_bytes = data_type == 1 ? 14 : data_type == 2 ? 8 : 0;
        if (point_bytes == 0) r.Fail(p, StrCat("package of unknown LVX2 data type ", data_type));
        if (length % point_bytes != 0)
          r.Fail(p, StrCat("package length ", length, " is not a multiple of ", point_bytes));
        n_points = length / point_bytes;
      } else {
        const uint8_t ts_type = r.Get<uint8_t>(p + 9);
        data_type = r.Get<uint8_t>(p + 10);
        std::memcpy(&ts, bytes.data() + p + 11, 8);
        if (ts_type == 3) {
          // PPS+GPS/UTC: year-2000, month, day, hour, then u32 microseconds in the hour.
          uint32_t us = 0;
          std::memcpy(&us, bytes.data() + p + 15, 4);
          ts = static_cast<uint64_t>(us) * 1000ULL;
        }
        if (out.version == LvxVersion::kV1_0 && data_type == 0) {
          n_points = 100;
          point_bytes = 13;
        } else {
          n_points = static_cast<size_t>(LvxPointsPerPackage(data_type));
          point_bytes = static_cast<size_t>(LvxBytesPerPoint(data_type));
        }
        if (n_points == 0) r.Fail(p, StrCat("package of unknown data type ", data_type));
      }
      const size_t body = p + package_header;
      r.Need(body, n_points * point_bytes, StrCat("a package of data type ", data_type).c_str());
      if (body + n_points * point_bytes > next) {
        r.Fail(p, StrCat("package of data type ", data_type, " runs past its frame's end at byte ",
                         next));
      }
      ++out.packages;
      if (data_type == 6 && out.version != LvxVersion::kV2) {
        ++out.imu_packages;
        p = body + n_points * point_bytes;
        continue;
      }
      if (std::find(out.data_types.begin(), out.data_types.end(), data_type) ==
          out.data_types.end()) {
        out.data_types.push_back(data_type);
      }
      // x, y, z as signed millimetres (int32), reflectivity, and a tag byte when the type has one:
      // the Cartesian layout shared by LVX2 type 1 and LVX v1 types 0, 2, 4 and 7.
      auto cartesian_mm = [&](size_t at, bool has_tag) {
        LidarPoint pt;
        pt.x = r.Get<int32_t>(at) / 1000.0f;
        pt.y = r.Get<int32_t>(at + 4) / 1000.0f;
        pt.z = r.Get<int32_t>(at + 8) / 1000.0f;
        pt.reflectivity = r.Get<uint8_t>(at + 12);
        if (has_tag) pt.tag = r.Get<uint8_t>(at + 13);
        return pt;
      };
      auto keep = [&](LidarPoint pt) {
        pt.timestamp_ns = ts;
        const bool zero = pt.x == 0.0f && pt.y == 0.0f && pt.z == 0.0f;
        if (zero) ++out.zero_points;
        if (!zero || options.keep_zero_points) out.points.push_back(pt);
      };
      for (size_t k = 0; k < n_points; ++k) {
        const size_t q = body + k * point_bytes;
        if (out.version == LvxVersion::kV2) {
          LidarPoint pt;
          if (data_type == 1) {
            pt = cartesian_mm(q, /*has_tag=*/true);
          } else {
            pt.x = r.Get<int16_t>(q) / 100.0f;
            pt.y = r.Get<int16_t>(q + 2) / 100.0f;
            pt.z = r.Get<int16_t>(q + 4) / 100.0f;
            pt.reflectivity = r.Get<uint8_t>(q + 6);
            pt.tag = r.Get<uint8_t>(q + 7);
          }
          keep(pt);
          continue;
        }
        if (out.version == LvxVersion::kV1_0 && data_type == 0) {
          LidarPoint pt;
          pt.x = r.Get<float>(q);
          pt.y = r.Get<float>(q + 4);
          pt.z = r.Get<float>(q + 8);
          pt.reflectivity = r.Get<uint8_t>(q + 12);
          keep(pt);
          continue;
        }
        switch (data_type) {
          case 0:
          case 2:
            keep(cartesian_mm(q, /*has_tag=*/data_type == 2));
            break;
          case 1:
          case 3: {
            LidarPoint pt =
                FromSpherical(r.Get<uint32_t>(q), r.Get<uint16_t>(q + 4), r.Get<uint16_t>(q + 6),
                              r.Get<uint8_t>(q + 8), data_type == 3 ? r.Get<uint8_t>(q + 9) : 0);
            keep(pt);
            break;
          }
          case 4:
          case 7: {
            const int returns = ReturnsOf(data_type);
            for (int k2 = 0; k2 < returns; ++k2) {
              LidarPoint pt = cartesian_mm(q + static_cast<size_t>(k2) * 14, /*has_tag=*/true);
              pt.return_index = static_cast<uint8_t>(k2);
              keep(pt);
            }
            break;
          }
          case 5:
          case 8: {
            const int returns = ReturnsOf(data_type);
            const uint16_t theta = r.Get<uint16_t>(q), phi = r.Get<uint16_t>(q + 2);
            for (int k2 = 0; k2 < returns; ++k2) {
              const size_t s = q + 4 + static_cast<size_t>(k2) * 6;
              LidarPoint pt = FromSpherical(r.Get<uint32_t>(s), theta, phi, r.Get<uint8_t>(s + 4),
                                            r.Get<uint8_t>(s + 5));
              pt.return_index = static_cast<uint8_t>(k2);
              keep(pt);
            }
            break;
          }
          default:
            r.Fail(p, StrCat("package of unknown data type ", data_type));
        }
      }
      p = body + n_points * point_bytes;
    }
    ++out.frames;
    ++expected_index;
    off = next;
  }
  return out;
}

void WriteLvx(const std::filesystem::path& path, const std::vector<LvxDevice>& devices,
              const std::vector<LidarPoint>& points, const LvxWriteOptions& options) {
  options.Check();
  if (devices.empty()) throw Error(kComponent, "WriteLvx: no device", ErrorKind::kUsage);
  Writer w;
  w.Str("livox_tech", 16);
  const bool v2 = options.version == LvxVersion::kV2;
  const bool v10 = options.version == LvxVersion::kV1_0;
  w.Put<uint8_t>(v2 ? 2 : 1);
  w.Put<uint8_t>(options.version == LvxVersion::kV1_1 ? 1 : 0);
  w.Put<uint8_t>(0);
  w.Put<uint8_t>(0);
  w.Put<uint32_t>(kMagic);
  if (!v10) w.Put<uint32_t>(options.frame_duration_ms);
  w.Put<uint8_t>(static_cast<uint8_t>(devices.size()));
  for (const LvxDevice& d : devices) {
    w.Str(d.lidar_sn, 16);
    w.Str(d.hub_sn, 16);
    if (v2) {
      w.Put<uint32_t>(d.lidar_id);
      w.Put<uint8_t>(8);  // lidar_type
      w.Put<uint8_t>(d.type);
    } else {
      w.Put<uint8_t>(d.index);
      w.Put<uint8_t>(d.type);
    }
    if (!v10) w.Put<uint8_t>(d.extrinsic_enable ? 1 : 0);
    for (float f : {d.roll_deg, d.pitch_deg, d.yaw_deg, d.x_m, d.y_m, d.z_m}) w.Put<float>(f);
  }

  const int data_type = v10 ? 0 : options.data_type;
  const int returns = v2 ? 1 : ReturnsOf(data_type);
  const size_t per_package = v2 ? 96 : static_cast<size_t>(LvxPointsPerPackage(data_type));
  const size_t firings = points.size() / static_cast<size_t>(returns);
  const uint64_t frame_ns = static_cast<uint64_t>(options.frame_duration_ms) * 1000000ULL;
  const uint64_t t_first = points.empty() ? 0 : points.front().timestamp_ns;

  size_t firing = 0;
  uint64_t frame_index = 0;
  while (firing < firings || frame_index == 0) {
    const size_t frame_start = w.size();
    w.Put<uint64_t>(frame_start);
    w.Put<uint64_t>(0);  // next_offset, patched below
    w.Put<uint64_t>(frame_index);
    if (v10) w.Put<uint64_t>(0);  // packet_count, patched below
    uint64_t packages = 0;
    const uint64_t frame_end_ns = t_first + (frame_index + 1) * frame_ns;
    while (firing < firings &&
           (points[firing * returns].timestamp_ns < frame_end_ns || packages == 0)) {
      const size_t n = std::min(per_package, firings - firing);
      const uint64_t ts = points[firing * returns].timestamp_ns;
      if (v2) {
        const size_t pb = data_type == 1 ? 14 : 8;
        w.Put<uint8_t>(0);                     // version
        w.Put<uint32_t>(devices[0].lidar_id);  // lidar_id
        w.Put<uint8_t>(8);                     // lidar_type
        w.Put<uint8_t>(options.timestamp_type);
        w.Put<uint64_t>(ts);
        w.Put<uint16_t>(static_cast<uint16_t>(packages));
        w.Put<uint8_t>(static_cast<uint8_t>(data_type));
        w.Put<uint32_t>(static_cast<uint32_t>(n * pb));
        w.Put<uint8_t>(static_cast<uint8_t>(frame_index));
        w.Put<uint32_t>(0);  // reserved[4]
      } else {
        w.Put<uint8_t>(devices[0].index);
        w.Put<uint8_t>(5);  // package version
        w.Put<uint8_t>(1);  // slot
        w.Put<uint8_t>(1);  // lidar id
        w.Put<uint8_t>(0);
        w.Put<uint32_t>(0);  // status
        w.Put<uint8_t>(options.timestamp_type);
        w.Put<uint8_t>(static_cast<uint8_t>(data_type));
        w.Put<uint64_t>(ts);
      }
      // A package always holds its full count of points; short ones are padded with zeros
      // ("no return"), as the sensor does.
      const size_t slots = v2 ? n : per_package;
      for (size_t k = 0; k < slots; ++k) {
        const bool real = k < n;
        const LidarPoint zero{};
        const LidarPoint& p = real ? points[(firing + k) * returns] : zero;
        if (v2) {
          if (data_type == 1) {
            w.Put<int32_t>(Mm(p.x));
            w.Put<int32_t>(Mm(p.y));
            w.Put<int32_t>(Mm(p.z));
          } else {
            w.Put<int16_t>(Cm(p.x));
            w.Put<int16_t>(Cm(p.y));
            w.Put<int16_t>(Cm(p.z));
          }
          w.Put<uint8_t>(p.reflectivity);
          w.Put<uint8_t>(p.tag);
          continue;
        }
        if (v10) {
          w.Put<float>(p.x);
          w.Put<float>(p.y);
          w.Put<float>(p.z);
          w.Put<uint8_t>(p.reflectivity);
          continue;
        }
        switch (data_type) {
          case 0:
          case 2:
            w.Put<int32_t>(Mm(p.x));
            w.Put<int32_t>(Mm(p.y));
            w.Put<int32_t>(Mm(p.z));
            w.Put<uint8_t>(p.reflectivity);
            if (data_type == 2) w.Put<uint8_t>(p.tag);
            break;
          case 1:
          case 3: {
            uint32_t depth;
            uint16_t th, ph;
            ToSpherical(p, &depth, &th, &ph);
            w.Put<uint32_t>(depth);
            w.Put<uint16_t>(th);
            w.Put<uint16_t>(ph);
            w.Put<uint8_t>(p.reflectivity);
            if (data_type == 3) w.Put<uint8_t>(p.tag);
            break;
          }
          case 4:
          case 7:
            for (int k2 = 0; k2 < returns; ++k2) {
              const LidarPoint& q = real ? points[(firing + k) * returns + k2] : zero;
              w.Put<int32_t>(Mm(q.x));
              w.Put<int32_t>(Mm(q.y));
              w.Put<int32_t>(Mm(q.z));
              w.Put<uint8_t>(q.reflectivity);
              w.Put<uint8_t>(q.tag);
            }
            break;
          case 5:
          case 8: {
            // One direction for all returns: that of the first.
            uint32_t depth;
            uint16_t th, ph;
            ToSpherical(p, &depth, &th, &ph);
            w.Put<uint16_t>(th);
            w.Put<uint16_t>(ph);
            for (int k2 = 0; k2 < returns; ++k2) {
              const LidarPoint& q = real ? points[(firing + k) * returns + k2] : zero;
              uint32_t d2;
              uint16_t t2, p2;
              ToSpherical(q, &d2, &t2, &p2);
              w.Put<uint32_t>(d2);
              w.Put<uint8_t>(q.reflectivity);
              w.Put<uint8_t>(q.tag);
            }
            break;
          }
          default:
            throw Error(kComponent,
                        StrCat("WriteLvx: data type ", data_type, " cannot be written"));
        }
      }
      firing += n;
      ++packages;
    }
    w.PutAt<uint64_t>(frame_start + 8, w.size());
    if (v10) w.PutAt<uint64_t>(frame_start + 24, packages);
    ++frame_index;
    if (firings == 0) break;
  }
  WriteFileAtomic(path, w.data());
}

}  // namespace avd::lidar
