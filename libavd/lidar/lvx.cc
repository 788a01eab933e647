#include "libavd/lidar/lvx.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <numbers>

#include "libavd/core/error.h"
#include "libavd/core/paths.h"
#include "libavd/core/stats.h"

namespace avd::lidar {
namespace {
constexpr const char* kComponent = "lidar.lvx";
constexpr uint32_t kMagic = 0xAC0EA767;
constexpr size_t kPublicHeader = 24;
constexpr double kDegPerUnit = 0.01;  // spherical angles are in 0.01 degree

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

// How a package of one point data type is laid out (Livox LVX spec; docs/formats.md): one row
// per type, read by the reader, the writer and the size checks alike.
enum class Coords {
  kNone,             // type 6: an IMU sample, not points
  kFloatM,           // LVX v1.0 type 0: x, y, z as float metres, reflectivity
  kCartesianMm,      // x, y, z as int32 mm, reflectivity, [tag]; 14 bytes a return
  kCartesianCm,      // LVX2 type 2: x, y, z as int16 cm, reflectivity, tag
  kSpherical,        // depth u32 mm, theta u16, phi u16 (0.01 deg), reflectivity, [tag]
  kSphericalShared,  // theta, phi once, then depth, reflectivity, tag per return (6 bytes)
};
struct PointType {
  int points_per_package;  // records in a package (0: decided by the package length)
  int bytes_per_point;     // bytes of one record
  int returns;             // points per record: 1, or 2 / 3 for dual / triple return
  Coords coords;
  bool tag;
};
constexpr PointType kV1Types[] = {
    {100, 13, 1, Coords::kCartesianMm, false},  {100, 9, 1, Coords::kSpherical, false},
    {96, 14, 1, Coords::kCartesianMm, true},    {96, 10, 1, Coords::kSpherical, true},
    {48, 28, 2, Coords::kCartesianMm, true},    {48, 16, 2, Coords::kSphericalShared, true},
    {1, 24, 0, Coords::kNone, false},           {30, 42, 3, Coords::kCartesianMm, true},
    {30, 22, 3, Coords::kSphericalShared, true}};
constexpr PointType kV1_0Type0 = {100, 13, 1, Coords::kFloatM, false};
constexpr PointType kV2Types[] = {{0, 0, 0, Coords::kNone, false},
                                  {0, 14, 1, Coords::kCartesianMm, true},
                                  {0, 8, 1, Coords::kCartesianCm, true}};

// The row of `data_type` in `version`, or nullptr when the version has no such type.
const PointType* PointTypeOf(LvxVersion version, int data_type) {
  if (version == LvxVersion::kV2) {
    return data_type == 1 || data_type == 2 ? &kV2Types[data_type] : nullptr;
  }
  if (version == LvxVersion::kV1_0 && data_type == 0) return &kV1_0Type0;
  return data_type >= 0 && data_type < 9 ? &kV1Types[data_type] : nullptr;
}

int ReturnsOf(int data_type) {
  const PointType* t = PointTypeOf(LvxVersion::kV1_1, data_type);
  return t && t->returns > 0 ? t->returns : 1;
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
  const PointType* p = PointTypeOf(LvxVersion::kV1_1, t);
  return p ? p->points_per_package : 0;
}

int LvxBytesPerPoint(int t) {
  const PointType* p = PointTypeOf(LvxVersion::kV1_1, t);
  return p ? p->bytes_per_point : 0;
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

namespace {
// The public header: signature, version, magic.
LvxVersion ReadPublicHeader(const Reader& r, const std::string& bytes) {
  r.Need(0, kPublicHeader, "the public header");
  if (std::memcmp(bytes.data(), "livox_tech", 10) != 0) {
    r.Fail(0, "not an LVX file (signature is not \"livox_tech\")");
  }
  const uint8_t v0 = r.Get<uint8_t>(16), v1 = r.Get<uint8_t>(17);
  const uint32_t magic = r.Get<uint32_t>(20);
  if (magic != kMagic)
    r.Fail(20, StrCat("bad magic 0x", std::hex, magic, " (expected 0xac0ea767)"));
  if (v0 == 1 && v1 == 1) return LvxVersion::kV1_1;
  if (v0 == 1 && v1 == 0) return LvxVersion::kV1_0;
  if (v0 == 2 && v1 == 0) return LvxVersion::kV2;
  r.Fail(16, StrCat("unknown LVX version ", int(v0), ".", int(v1), ".", int(r.Get<uint8_t>(18)),
                    ".", int(r.Get<uint8_t>(19))));
}

// One device info block of `size` bytes at `off`.
LvxDevice ReadDevice(const Reader& r, size_t off, LvxVersion version, int i) {
  LvxDevice d;
  d.lidar_sn = r.Str(off, 16);
  d.hub_sn = r.Str(off + 16, 16);
  size_t p = off + 32;
  if (version == LvxVersion::kV2) {
    d.lidar_id = r.Get<uint32_t>(p);
    p += 4;
    p += 1;  // lidar_type
    d.type = r.Get<uint8_t>(p++);
    d.index = static_cast<uint8_t>(i);
  } else {
    d.index = r.Get<uint8_t>(p++);
    d.type = r.Get<uint8_t>(p++);
  }
  if (version != LvxVersion::kV1_0) d.extrinsic_enable = r.Get<uint8_t>(p++) != 0;
  d.roll_deg = r.Get<float>(p);
  d.pitch_deg = r.Get<float>(p + 4);
  d.yaw_deg = r.Get<float>(p + 8);
  d.x_m = r.Get<float>(p + 12);
  d.y_m = r.Get<float>(p + 16);
  d.z_m = r.Get<float>(p + 20);
  return d;
}

// The private header (frame duration, device count) and the device infos; returns the offset
// of the first frame.
size_t ReadDevices(const Reader& r, LvxFile* out) {
  size_t off = kPublicHeader;
  uint8_t device_count = 0;
  if (out->version == LvxVersion::kV1_0) {
    r.Need(off, 1, "the private header");
    device_count = r.Get<uint8_t>(off);
    off += 1;
  } else {
    r.Need(off, 5, "the private header");
    out->frame_duration_ms = r.Get<uint32_t>(off);
    device_count = r.Get<uint8_t>(off + 4);
    off += 5;
  }
  const size_t dev_size = out->version == LvxVersion::kV1_0   ? 58
                          : out->version == LvxVersion::kV1_1 ? 59
                                                              : 63;
  for (int i = 0; i < device_count; ++i) {
    r.Need(off, dev_size, StrCat("device info ", i).c_str());
    out->devices.push_back(ReadDevice(r, off, out->version, i));
    off += dev_size;
  }
  return off;
}

struct PackageHeader {
  int data_type = 0;
  uint64_t timestamp_ns = 0;
  const PointType* type = nullptr;
  size_t points = 0;  // records
};

PackageHeader ReadPackageHeader(const Reader& r, size_t p, LvxVersion version) {
  PackageHeader h;
  if (version == LvxVersion::kV2) {
    h.timestamp_ns = r.Get<uint64_t>(p + 7);
    h.data_type = r.Get<uint8_t>(p + 17);
    const uint32_t length = r.Get<uint32_t>(p + 18);
    h.type = PointTypeOf(version, h.data_type);
    if (!h.type) r.Fail(p, StrCat("package of unknown LVX2 data type ", h.data_type));
    const auto bytes = static_cast<uint32_t>(h.type->bytes_per_point);
    if (length % bytes != 0)
      r.Fail(p, StrCat("package length ", length, " is not a multiple of ", bytes));
    h.points = length / bytes;
    return h;
  }
  const uint8_t ts_type = r.Get<uint8_t>(p + 9);
  h.data_type = r.Get<uint8_t>(p + 10);
  h.timestamp_ns = r.Get<uint64_t>(p + 11);
  if (ts_type == 3) {
    // PPS+GPS/UTC: year-2000, month, day, hour, then u32 microseconds in the hour.
    h.timestamp_ns = static_cast<uint64_t>(r.Get<uint32_t>(p + 15)) * 1000ULL;
  }
  h.type = PointTypeOf(version, h.data_type);
  if (!h.type) r.Fail(p, StrCat("package of unknown data type ", h.data_type));
  h.points = static_cast<size_t>(h.type->points_per_package);
  return h;
}

// The points of one record at `q`, passed to `keep` (return_index set for multi-return types).
template <class Keep>
void DecodeRecord(const Reader& r, size_t q, const PointType& t, Keep& keep) {
  auto cartesian_mm = [&](size_t at) {
    LidarPoint pt;
    pt.x = r.Get<int32_t>(at) / 1000.0f;
    pt.y = r.Get<int32_t>(at + 4) / 1000.0f;
    pt.z = r.Get<int32_t>(at + 8) / 1000.0f;
    pt.reflectivity = r.Get<uint8_t>(at + 12);
    if (t.tag) pt.tag = r.Get<uint8_t>(at + 13);
    return pt;
  };
  for (int k = 0; k < t.returns; ++k) {
    const auto ks = static_cast<size_t>(k);
    LidarPoint pt;
    switch (t.coords) {
      case Coords::kNone:
        return;
      case Coords::kFloatM:
        pt.x = r.Get<float>(q);
        pt.y = r.Get<float>(q + 4);
        pt.z = r.Get<float>(q + 8);
        pt.reflectivity = r.Get<uint8_t>(q + 12);
        break;
      case Coords::kCartesianMm:
        pt = cartesian_mm(q + ks * 14);
        break;
      case Coords::kCartesianCm:
        pt.x = r.Get<int16_t>(q) / 100.0f;
        pt.y = r.Get<int16_t>(q + 2) / 100.0f;
        pt.z = r.Get<int16_t>(q + 4) / 100.0f;
        pt.reflectivity = r.Get<uint8_t>(q + 6);
        pt.tag = r.Get<uint8_t>(q + 7);
        break;
      case Coords::kSpherical:
        pt = FromSpherical(r.Get<uint32_t>(q), r.Get<uint16_t>(q + 4), r.Get<uint16_t>(q + 6),
                           r.Get<uint8_t>(q + 8), t.tag ? r.Get<uint8_t>(q + 9) : 0);
        break;
      case Coords::kSphericalShared: {
        const size_t s = q + 4 + ks * 6;
        pt = FromSpherical(r.Get<uint32_t>(s), r.Get<uint16_t>(q), r.Get<uint16_t>(q + 2),
                           r.Get<uint8_t>(s + 4), r.Get<uint8_t>(s + 5));
        break;
      }
    }
    pt.return_index = static_cast<uint8_t>(k);
    keep(pt);
  }
}

// The frame at `off` (index `index`): its header, checked against the file, and its packages.
// Returns the offset of the next frame.
size_t ReadFrame(const Reader& r, size_t off, int64_t index, const LvxReadOptions& options,
                 LvxFile* out) {
  const size_t frame_header = out->version == LvxVersion::kV1_0 ? 32 : 24;
  const size_t package_header = out->version == LvxVersion::kV2 ? 27 : 19;
  r.Need(off, frame_header, StrCat("frame ", index, "'s header").c_str());
  const uint64_t current = r.Get<uint64_t>(off);
  const uint64_t next = r.Get<uint64_t>(off + 8);
  if (current != off) {
    r.Fail(off,
           StrCat("frame ", index, ": current_offset ", current, " is not where the frame lies"));
  }
  if (next <= current) {
    r.Fail(off,
           StrCat("frame ", index, ": next_offset ", next, " before current_offset ", current));
  }
  if (next > r.size()) {
    r.Fail(off, StrCat("frame ", index, ": next_offset ", next, " past the end of the file (",
                       r.size(), " bytes)"));
  }
  size_t p = off + frame_header;
  while (p < next) {
    r.Need(p, package_header, "a package header");
    const PackageHeader h = ReadPackageHeader(r, p, out->version);
    const auto record = static_cast<size_t>(h.type->bytes_per_point);
    const size_t body = p + package_header, end = body + h.points * record;
    r.Need(body, h.points * record, StrCat("a package of data type ", h.data_type).c_str());
    if (end > next) {
      r.Fail(p, StrCat("package of data type ", h.data_type, " runs past its frame's end at byte ",
                       next));
    }
    ++out->packages;
    p = end;
    if (h.type->coords == Coords::kNone) {
      ++out->imu_packages;
      continue;
    }
    if (std::find(out->data_types.begin(), out->data_types.end(), h.data_type) ==
        out->data_types.end()) {
      out->data_types.push_back(h.data_type);
    }
    auto keep = [&](LidarPoint pt) {
      pt.timestamp_ns = h.timestamp_ns;
      const bool zero = pt.x == 0.0f && pt.y == 0.0f && pt.z == 0.0f;
      if (zero) ++out->zero_points;
      if (!zero || options.keep_zero_points) out->points.push_back(pt);
    };
    for (size_t k = 0; k < h.points; ++k) DecodeRecord(r, body + k * record, *h.type, keep);
  }
  return next;
}
}  // namespace

LvxFile ReadLvx(const std::filesystem::path& path, const LvxReadOptions& options) {
  std::string bytes;
  try {
    bytes = ReadFile(path);
  } catch (const Error& e) {
    throw Error(kComponent, e.message());
  }
  const Reader r(bytes, path.string());
  LvxFile out;
  out.version = ReadPublicHeader(r, bytes);
  size_t off = ReadDevices(r, &out);
  for (int64_t index = 0; off < r.size(); ++index) {
    off = ReadFrame(r, off, index, options, &out);
    ++out.frames;
  }
  return out;
}

namespace {
// The public header and the device blocks (formats.md, "Livox LVX").
void WriteHeaders(Writer& w, const std::vector<LvxDevice>& devices, const LvxWriteOptions& o) {
  const bool v2 = o.version == LvxVersion::kV2;
  const bool v10 = o.version == LvxVersion::kV1_0;
  w.Str("livox_tech", 16);
  w.Put<uint8_t>(v2 ? 2 : 1);
  w.Put<uint8_t>(o.version == LvxVersion::kV1_1 ? 1 : 0);
  w.Put<uint8_t>(0);
  w.Put<uint8_t>(0);
  w.Put<uint32_t>(kMagic);
  if (!v10) w.Put<uint32_t>(o.frame_duration_ms);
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
}

// A package's header: LVX2's 27 bytes or LVX v1's 19.
void WritePackageHeader(Writer& w, const LvxDevice& device, const LvxWriteOptions& o, int data_type,
                        uint64_t ts, uint64_t package, size_t n, uint64_t frame_index) {
  if (o.version == LvxVersion::kV2) {
    const size_t pb = data_type == 1 ? 14 : 8;
    w.Put<uint8_t>(0);                 // version
    w.Put<uint32_t>(device.lidar_id);  // lidar_id
    w.Put<uint8_t>(8);                 // lidar_type
    w.Put<uint8_t>(o.timestamp_type);
    w.Put<uint64_t>(ts);
    w.Put<uint16_t>(static_cast<uint16_t>(package));
    w.Put<uint8_t>(static_cast<uint8_t>(data_type));
    w.Put<uint32_t>(static_cast<uint32_t>(n * pb));
    w.Put<uint8_t>(static_cast<uint8_t>(frame_index));
    w.Put<uint32_t>(0);  // reserved[4]
    return;
  }
  w.Put<uint8_t>(device.index);
  w.Put<uint8_t>(5);  // package version
  w.Put<uint8_t>(1);  // slot
  w.Put<uint8_t>(1);  // lidar id
  w.Put<uint8_t>(0);
  w.Put<uint32_t>(0);  // status
  w.Put<uint8_t>(o.timestamp_type);
  w.Put<uint8_t>(static_cast<uint8_t>(data_type));
  w.Put<uint64_t>(ts);
}

// One record of `data_type`: the firing's `returns` points, from `first` (all zero: "no
// return", the padding of a short package).
void WriteRecord(Writer& w, const LidarPoint* first, int returns, int data_type,
                 LvxVersion version) {
  const LidarPoint zero{};
  const LidarPoint& p = first ? *first : zero;
  auto ret = [&](int k) -> const LidarPoint& { return first ? first[k] : zero; };
  auto cartesian_mm = [&](const LidarPoint& q) {
    w.Put<int32_t>(Mm(q.x));
    w.Put<int32_t>(Mm(q.y));
    w.Put<int32_t>(Mm(q.z));
  };
  if (version == LvxVersion::kV2) {
    if (data_type == 1) {
      cartesian_mm(p);
    } else {
      w.Put<int16_t>(Cm(p.x));
      w.Put<int16_t>(Cm(p.y));
      w.Put<int16_t>(Cm(p.z));
    }
    w.Put<uint8_t>(p.reflectivity);
    w.Put<uint8_t>(p.tag);
    return;
  }
  if (version == LvxVersion::kV1_0) {
    w.Put<float>(p.x);
    w.Put<float>(p.y);
    w.Put<float>(p.z);
    w.Put<uint8_t>(p.reflectivity);
    return;
  }
  uint32_t depth;
  uint16_t th, ph;
  switch (data_type) {
    case 0:
    case 2:
      cartesian_mm(p);
      w.Put<uint8_t>(p.reflectivity);
      if (data_type == 2) w.Put<uint8_t>(p.tag);
      break;
    case 1:
    case 3:
      ToSpherical(p, &depth, &th, &ph);
      w.Put<uint32_t>(depth);
      w.Put<uint16_t>(th);
      w.Put<uint16_t>(ph);
      w.Put<uint8_t>(p.reflectivity);
      if (data_type == 3) w.Put<uint8_t>(p.tag);
      break;
    case 4:
    case 7:
      for (int k = 0; k < returns; ++k) {
        cartesian_mm(ret(k));
        w.Put<uint8_t>(ret(k).reflectivity);
        w.Put<uint8_t>(ret(k).tag);
      }
      break;
    case 5:
    case 8:
      // One direction for all returns: that of the first.
      ToSpherical(p, &depth, &th, &ph);
      w.Put<uint16_t>(th);
      w.Put<uint16_t>(ph);
      for (int k = 0; k < returns; ++k) {
        ToSpherical(ret(k), &depth, &th, &ph);
        w.Put<uint32_t>(depth);
        w.Put<uint8_t>(ret(k).reflectivity);
        w.Put<uint8_t>(ret(k).tag);
      }
      break;
    default:
      throw Error(kComponent, StrCat("WriteLvx: data type ", data_type, " cannot be written"));
  }
}
}  // namespace

void WriteLvx(const std::filesystem::path& path, const std::vector<LvxDevice>& devices,
              const std::vector<LidarPoint>& points, const LvxWriteOptions& options) {
  options.Check();
  if (devices.empty()) throw Error(kComponent, "WriteLvx: no device", ErrorKind::kUsage);
  Writer w;
  WriteHeaders(w, devices, options);
  const bool v2 = options.version == LvxVersion::kV2;
  const bool v10 = options.version == LvxVersion::kV1_0;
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
      WritePackageHeader(w, devices[0], options, data_type, points[firing * returns].timestamp_ns,
                         packages, n, frame_index);
      // A package always holds its full count of points; short ones are padded with zeros
      // ("no return"), as the sensor does.
      const size_t slots = v2 ? n : per_package;
      for (size_t k = 0; k < slots; ++k)
        WriteRecord(w, k < n ? &points[(firing + k) * returns] : nullptr, returns, data_type,
                    options.version);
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
