#include "libavd/dataset/h5.h"

#include <libdeflate.h>

#include <algorithm>
#include <cstring>
#include <limits>
#include <memory>
#include <mutex>

#include "libavd/core/error.h"

namespace avd::dataset::h5 {
namespace {
constexpr const char* kComponent = "dataset.h5";

// The text of HDF5's innermost error, for our messages.
std::string LastH5Error() {
  std::string msg;
  H5Ewalk2(
      H5E_DEFAULT, H5E_WALK_UPWARD,
      [](unsigned, const H5E_error2_t* e, void* data) -> herr_t {
        auto* m = static_cast<std::string*>(data);
        if (m->empty() && e->desc) *m = e->desc;
        return 0;
      },
      &msg);
  return msg;
}

[[noreturn]] void Fail(const std::string& what) {
  const std::string detail = LastH5Error();
  throw Error(kComponent, detail.empty() ? what : what + ": " + detail);
}

// "/abs/train.h5: /sequences/s1/video: cannot read row 3: <HDF5's reason>": the file and the
// object of a read that failed. HDF5's reason is taken first: naming the object clears it.
[[noreturn]] void FailAt(hid_t obj, const std::string& what) {
  const std::string detail = LastH5Error();
  char file[4096] = {}, name[1024] = {};
  if (H5Fget_name(obj, file, sizeof(file)) < 0) file[0] = 0;
  if (H5Iget_name(obj, name, sizeof(name)) < 0) name[0] = 0;
  const std::string msg = StrCat(file[0] ? file : "(unknown file)", ": ",
                                 name[0] ? name : "(unnamed object)", ": ", what);
  throw Error(kComponent, detail.empty() ? msg : msg + ": " + detail);
}

hid_t Check(hid_t id, const std::string& what) {
  if (id < 0) Fail(what);
  return id;
}

void Check(herr_t r, const std::string& what) {
  if (r < 0) Fail(what);
}

// Object creation properties for deterministic files: no access/modify times in headers.
Handle Ocpl(hid_t cls) {
  Handle p(Check(H5Pcreate(cls), "H5Pcreate"));
  Check(H5Pset_obj_track_times(p.get(), false), "H5Pset_obj_track_times");
  return p;
}

Handle StringType() {
  Handle t(Check(H5Tcopy(H5T_C_S1), "H5Tcopy"));
  Check(H5Tset_size(t.get(), H5T_VARIABLE), "H5Tset_size");
  Check(H5Tset_cset(t.get(), H5T_CSET_UTF8), "H5Tset_cset");
  return t;
}

void WriteAttr(hid_t obj, const std::string& name, hid_t type, hid_t space, const void* data) {
  if (H5Aexists(obj, name.c_str()) > 0) Check(H5Adelete(obj, name.c_str()), "H5Adelete " + name);
  Handle a(Check(H5Acreate2(obj, name.c_str(), type, space, H5P_DEFAULT, H5P_DEFAULT),
                 "attribute " + name));
  Check(H5Awrite(a.get(), type, data), "writing attribute " + name);
}
}  // namespace

void FlushFile(hid_t file, const std::filesystem::path& path) {
  if (H5Fflush(file, H5F_SCOPE_GLOBAL) >= 0) return;
  std::error_code ec;
  const auto space = std::filesystem::space(path.parent_path(), ec);
  Fail(StrCat(
      "writing ", path.string(), " failed",
      ec ? std::string() : StrCat(" (", space.available / (1 << 20), " MiB free on its disk)")));
}

void Handle::Reset() {
  if (id_ < 0) return;
  switch (H5Iget_type(id_)) {
    case H5I_FILE:
      H5Fclose(id_);
      break;
    case H5I_GROUP:
      H5Gclose(id_);
      break;
    case H5I_DATASET:
      H5Dclose(id_);
      break;
    case H5I_DATASPACE:
      H5Sclose(id_);
      break;
    case H5I_DATATYPE:
      H5Tclose(id_);
      break;
    case H5I_ATTR:
      H5Aclose(id_);
      break;
    case H5I_GENPROP_LST:
      H5Pclose(id_);
      break;
    default:
      H5Idec_ref(id_);
      break;
  }
  id_ = H5I_INVALID_HID;
}

void SilenceErrors() {
  // HDF5 closes what is still open at exit; after a failed write (a full disk) that close
  // crashed, turning a clean error exit into a segfault. The process ends anyway: no exit hook.
  static std::once_flag once;
  std::call_once(once, [] { H5dont_atexit(); });
  // The thread-safe library keeps an error stack per thread: each thread silences its own (our
  // errors carry the stack's messages).
  thread_local bool silenced = false;
  if (!silenced) {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    silenced = true;
  }
}

Handle CreateFile(const std::filesystem::path& path) {
  SilenceErrors();
  Handle fcpl(Check(H5Pcreate(H5P_FILE_CREATE), "H5Pcreate"));
  Check(H5Pset_obj_track_times(fcpl.get(), false), "H5Pset_obj_track_times");
  return Handle(Check(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, fcpl.get(), H5P_DEFAULT),
                      "cannot create " + path.string()));
}

Handle OpenFile(const std::filesystem::path& path, bool writable) {
  SilenceErrors();
  return Handle(Check(H5Fopen(path.c_str(), writable ? H5F_ACC_RDWR : H5F_ACC_RDONLY, H5P_DEFAULT),
                      "cannot open " + path.string() + " as HDF5"));
}

Handle CreateGroup(hid_t loc, const std::string& name) {
  Handle gcpl = Ocpl(H5P_GROUP_CREATE);
  return Handle(
      Check(H5Gcreate2(loc, name.c_str(), H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), "group " + name));
}

Handle OpenGroup(hid_t loc, const std::string& name) {
  SilenceErrors();
  const hid_t g = H5Gopen2(loc, name.c_str(), H5P_DEFAULT);
  if (g < 0) FailAt(loc, StrCat("no group ", name));
  return Handle(g);
}

Handle OpenDataset(hid_t loc, const std::string& name) {
  SilenceErrors();
  const hid_t d = H5Dopen2(loc, name.c_str(), H5P_DEFAULT);
  if (d < 0) FailAt(loc, StrCat("no dataset ", name));
  return Handle(d);
}

bool Exists(hid_t loc, const std::string& name) {
  SilenceErrors();
  return H5Lexists(loc, name.c_str(), H5P_DEFAULT) > 0;
}

void SetAttr(hid_t obj, const std::string& name, double v) {
  Handle s(H5Screate(H5S_SCALAR));
  WriteAttr(obj, name, H5T_NATIVE_DOUBLE, s.get(), &v);
}

void SetAttr(hid_t obj, const std::string& name, int64_t v) {
  Handle s(H5Screate(H5S_SCALAR));
  WriteAttr(obj, name, H5T_NATIVE_INT64, s.get(), &v);
}

void SetAttr(hid_t obj, const std::string& name, const std::string& v) {
  Handle s(H5Screate(H5S_SCALAR));
  Handle t = StringType();
  const char* p = v.c_str();
  WriteAttr(obj, name, t.get(), s.get(), &p);
}

void SetAttr(hid_t obj, const std::string& name, const std::vector<double>& v) {
  const hsize_t n = v.size();
  Handle s(H5Screate_simple(1, &n, nullptr));
  WriteAttr(obj, name, H5T_NATIVE_DOUBLE, s.get(), v.data());
}

bool HasAttr(hid_t obj, const std::string& name) {
  SilenceErrors();
  return H5Aexists(obj, name.c_str()) > 0;
}

namespace {
// A scalar attribute opened for reading; errors name the file, the object and the attribute.
Handle OpenScalarAttr(hid_t obj, const std::string& name) {
  SilenceErrors();
  const hid_t a = H5Aopen(obj, name.c_str(), H5P_DEFAULT);
  if (a < 0) FailAt(obj, StrCat("no attribute ", name));
  Handle h(a);
  Handle space(H5Aget_space(a));
  if (H5Sget_simple_extent_npoints(space.get()) != 1)
    FailAt(obj, StrCat("attribute ", name, " is not a single value"));
  return h;
}
}  // namespace

double GetAttrDouble(hid_t obj, const std::string& name) {
  Handle a = OpenScalarAttr(obj, name);
  double v = 0;
  if (H5Aread(a.get(), H5T_NATIVE_DOUBLE, &v) < 0)
    FailAt(obj, StrCat("attribute ", name, " is not a number"));
  return v;
}

int64_t GetAttrInt(hid_t obj, const std::string& name) {
  Handle a = OpenScalarAttr(obj, name);
  int64_t v = 0;
  if (H5Aread(a.get(), H5T_NATIVE_INT64, &v) < 0)
    FailAt(obj, StrCat("attribute ", name, " is not an integer"));
  return v;
}

std::string GetAttrString(hid_t obj, const std::string& name) {
  Handle a = OpenScalarAttr(obj, name);
  Handle ftype(H5Aget_type(a.get()));
  if (H5Tget_class(ftype.get()) != H5T_STRING)
    FailAt(obj, StrCat("attribute ", name, " is not a string"));
  Handle t = StringType();
  char* p = nullptr;
  if (H5Tis_variable_str(ftype.get()) <= 0) {
    // A fixed-length string (h5py writes numpy bytes so): read it as such.
    const size_t n = H5Tget_size(ftype.get());
    std::string v(n, '\0');
    Handle ft(H5Tcopy(H5T_C_S1));
    H5Tset_size(ft.get(), n);
    if (H5Aread(a.get(), ft.get(), v.data()) < 0)
      FailAt(obj, StrCat("cannot read attribute ", name));
    v.resize(strnlen(v.data(), n));
    return v;
  }
  if (H5Aread(a.get(), t.get(), &p) < 0) FailAt(obj, StrCat("cannot read attribute ", name));
  std::string v = p ? p : "";
  Handle s(H5Aget_space(a.get()));
  H5Dvlen_reclaim(t.get(), s.get(), H5P_DEFAULT, &p);
  return v;
}

Handle CreateChunked(hid_t loc, const std::string& name, hid_t type,
                     const std::vector<hsize_t>& dims, const std::vector<hsize_t>& chunk,
                     int deflate_level) {
  Handle space(
      Check(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), "dataspace"));
  Handle dcpl = Ocpl(H5P_DATASET_CREATE);
  Check(H5Pset_chunk(dcpl.get(), static_cast<int>(chunk.size()), chunk.data()), "H5Pset_chunk");
  if (deflate_level > 0)
    // HDF5 takes levels 1-9; libdeflate, which deflates our chunks (WriteChunk), goes to 12.
    // The recorded level is only a note: inflating is the same at any level.
    Check(H5Pset_deflate(dcpl.get(), static_cast<unsigned>(std::min(deflate_level, 9))),
          "H5Pset_deflate");
  // Chunks are written whole; never pre-fill them.
  Check(H5Pset_fill_time(dcpl.get(), H5D_FILL_TIME_NEVER), "H5Pset_fill_time");
  Check(H5Pset_alloc_time(dcpl.get(), H5D_ALLOC_TIME_INCR), "H5Pset_alloc_time");
  return Handle(
      Check(H5Dcreate2(loc, name.c_str(), type, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
            "dataset " + name));
}

void WriteChunk(hid_t dataset, const std::vector<hsize_t>& offset, const void* data, size_t bytes,
                int level) {
  if (level <= 0) {
    // Filter mask bit 0 set means "the deflate filter was skipped for this chunk".
    Check(H5Dwrite_chunk(dataset, H5P_DEFAULT, 1u, offset.data(), bytes, data), "H5Dwrite_chunk");
    return;
  }
  thread_local std::vector<uint8_t> z;  // one buffer per writer thread, grown to the largest chunk
  const size_t n = Deflate(data, bytes, level, &z);
  Check(H5Dwrite_chunk(dataset, H5P_DEFAULT, 0u, offset.data(), n, z.data()), "H5Dwrite_chunk");
}

void CopyChunk(hid_t src, const std::vector<hsize_t>& from, hid_t dst,
               const std::vector<hsize_t>& to) {
  SilenceErrors();
  hsize_t stored = 0;
  if (H5Dget_chunk_storage_size(src, from.data(), &stored) < 0 || stored == 0)
    throw Error(kComponent, StrCat("no chunk stored at row ", from.empty() ? 0 : from[0]));
  thread_local std::vector<uint8_t> raw;
  raw.resize(stored);
  uint32_t filters = 0;
  Check(H5Dread_chunk(src, H5P_DEFAULT, from.data(), &filters, raw.data()), "H5Dread_chunk");
  Check(H5Dwrite_chunk(dst, H5P_DEFAULT, filters, to.data(), stored, raw.data()), "H5Dwrite_chunk");
}

Handle FixedString(size_t bytes) {
  Handle s(H5Tcopy(H5T_C_S1));
  H5Tset_size(s.get(), bytes);
  H5Tset_strpad(s.get(), H5T_STR_NULLTERM);
  return s;
}

void WriteFloats(hid_t loc, const std::string& name, const std::vector<float>& v, int level) {
  const hsize_t n = static_cast<hsize_t>(v.size());
  const hsize_t chunk = std::max<hsize_t>(1, std::min<hsize_t>(n, 1 << 16));
  Handle d = CreateChunked(loc, name, H5T_NATIVE_FLOAT, {n}, {chunk}, level);
  std::vector<float> last;
  for (hsize_t off = 0; off < n; off += chunk) {
    const float* from = v.data() + off;
    if (off + chunk > n) {
      last.assign(chunk, 0.0f);
      std::copy(from, from + (n - off), last.begin());
      from = last.data();
    }
    WriteChunk(d.get(), {off}, from, chunk * sizeof(float), level);
  }
}

void WriteTable(hid_t loc, const std::string& name, hid_t type, hsize_t n, const void* data,
                int level) {
  const hsize_t dims[1] = {n};
  Handle space(Check(H5Screate_simple(1, dims, nullptr), "dataspace"));
  Handle dcpl = Ocpl(H5P_DATASET_CREATE);
  const hsize_t chunk[1] = {std::max<hsize_t>(1, std::min<hsize_t>(n, 16384))};
  Check(H5Pset_chunk(dcpl.get(), 1, chunk), "H5Pset_chunk");
  if (level > 0)
    Check(H5Pset_deflate(dcpl.get(), static_cast<unsigned>(std::min(level, 9))), "H5Pset_deflate");
  Handle d(
      Check(H5Dcreate2(loc, name.c_str(), type, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
            "dataset " + name));
  if (n > 0) Check(H5Dwrite(d.get(), type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), "writing " + name);
}

void SetJsonAttr(hid_t obj, const std::string& name, const nlohmann::json& v) {
  if (v.is_string())
    SetAttr(obj, name, v.get<std::string>());
  else if (v.is_number_integer() || v.is_boolean())
    SetAttr(obj, name, v.get<int64_t>());
  else if (v.is_number())
    SetAttr(obj, name, v.get<double>());
  else if (v.is_null())
    SetAttr(obj, name, std::numeric_limits<double>::quiet_NaN());
  else if (v.is_array())
    SetAttr(obj, name, v.get<std::vector<double>>());
}

void WriteSmall(hid_t loc, const std::string& name, hid_t type, const std::vector<hsize_t>& dims,
                const void* data) {
  Handle space(
      Check(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), "dataspace"));
  Handle dcpl = Ocpl(H5P_DATASET_CREATE);
  Handle d(
      Check(H5Dcreate2(loc, name.c_str(), type, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
            "dataset " + name));
  if (!dims.empty() && dims[0] == 0) return;
  Check(H5Dwrite(d.get(), type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), "writing " + name);
}

void Copy(hid_t src_loc, const std::string& name, hid_t dst_loc, const std::string& dst_name) {
  SilenceErrors();
  Handle lcpl(Check(H5Pcreate(H5P_LINK_CREATE), "H5Pcreate"));
  Check(H5Ocopy(src_loc, name.c_str(), dst_loc, dst_name.c_str(), H5P_DEFAULT, lcpl.get()),
        "copying " + name);
}

namespace {
bool HasFilter(hid_t ds) {
  const Handle dcpl(H5Dget_create_plist(ds));
  return dcpl && H5Pget_nfilters(dcpl.get()) > 0;
}

// The whole chunk at `offset` into `out` (`bytes` once inflated): a direct chunk read, inflated
// with libdeflate (several times faster than HDF5's zlib path) unless the chunk is stored raw.
// Raw when the dataset has no filter, or when this chunk skipped it (filter mask bit 0): never
// guessed from the size, which a deflated chunk can happen to have.
enum class ChunkRead { kOk, kUnreadable, kRawSize };
ChunkRead ReadWholeChunk(hid_t ds, const hsize_t* offset, size_t bytes, void* out,
                         hsize_t* stored) {
  uint32_t filters = 0;
  *stored = 0;
  if (H5Dget_chunk_storage_size(ds, offset, stored) < 0 || *stored == 0)
    return ChunkRead::kUnreadable;
  thread_local std::vector<uint8_t> raw;
  raw.resize(*stored);
  if (H5Dread_chunk(ds, H5P_DEFAULT, offset, &filters, raw.data()) < 0)
    return ChunkRead::kUnreadable;
  if (filters & 1u || !HasFilter(ds)) {
    if (*stored != bytes) return ChunkRead::kRawSize;
    std::memcpy(out, raw.data(), bytes);
    return ChunkRead::kOk;
  }
  struct Freer {
    void operator()(libdeflate_decompressor* d) const { libdeflate_free_decompressor(d); }
  };
  thread_local std::unique_ptr<libdeflate_decompressor, Freer> dec(libdeflate_alloc_decompressor());
  size_t got = 0;
  return libdeflate_zlib_decompress(dec.get(), raw.data(), raw.size(), out, bytes, &got) ==
                     LIBDEFLATE_SUCCESS &&
                 got == bytes
             ? ChunkRead::kOk
             : ChunkRead::kUnreadable;
}
}  // namespace

// Frame i of a [T, ...] uint8 dataset stored a chunk per frame (ReadWholeChunk), or a plain
// hyperslab read when the layout is different.
void ReadFrame(hid_t ds, hsize_t i, size_t bytes, uint8_t* out, const std::string& where) {
  SilenceErrors();
  const hsize_t offset[4] = {i, 0, 0, 0};
  hsize_t stored = 0;
  switch (ReadWholeChunk(ds, offset, bytes, out, &stored)) {
    case ChunkRead::kOk:
      return;
    case ChunkRead::kRawSize:
      throw Error("dataset.reader", StrCat(where, ": frame ", i, " is a raw chunk of ", stored,
                                           " bytes where a frame takes ", bytes));
    case ChunkRead::kUnreadable:
      break;
  }
  ReadRows(ds, H5T_NATIVE_UINT8, i, 1, out);
}

void ReadFloatRange(hid_t ds, hsize_t first, hsize_t count, float* out, const std::string& where) {
  SilenceErrors();
  if (count == 0) return;
  const Handle dcpl(H5Dget_create_plist(ds));
  hsize_t chunk = 0;
  const bool chunked = dcpl && H5Pget_layout(dcpl.get()) == H5D_CHUNKED &&
                       H5Pget_chunk(dcpl.get(), 1, &chunk) == 1 && chunk > 0;
  const std::vector<hsize_t> dims = Dims(ds);
  if (dims.size() != 1 || first + count > dims[0])
    throw Error(kComponent, StrCat(where, ": samples ", first, "-", first + count,
                                   " lie outside the track (", dims.empty() ? 0 : dims[0], ")"));
  if (!chunked) return ReadRows(ds, H5T_NATIVE_FLOAT, first, count, out);
  thread_local std::vector<float> samples;
  samples.resize(chunk);
  for (hsize_t c = first / chunk; c * chunk < first + count; ++c) {
    const hsize_t at = c * chunk, lo = std::max(first, at),
                  hi = std::min(first + count, at + chunk);
    hsize_t stored = 0;
    if (ReadWholeChunk(ds, &at, chunk * sizeof(float), samples.data(), &stored) == ChunkRead::kOk) {
      std::memcpy(out + (lo - first), samples.data() + (lo - at), (hi - lo) * sizeof(float));
    } else {  // another layout than WriteFloats': HDF5 reads it
      ReadRows(ds, H5T_NATIVE_FLOAT, lo, hi - lo, out + (lo - first));
    }
  }
}

std::vector<hsize_t> Dims(hid_t dataset) {
  SilenceErrors();
  const hid_t sid = H5Dget_space(dataset);
  if (sid < 0) FailAt(dataset, StrCat("no dataspace"));
  Handle s(sid);
  const int n = H5Sget_simple_extent_ndims(s.get());
  std::vector<hsize_t> d(static_cast<size_t>(std::max(n, 0)));
  H5Sget_simple_extent_dims(s.get(), d.data(), nullptr);
  return d;
}

void ReadAll(hid_t dataset, hid_t type, void* out) {
  SilenceErrors();
  if (H5Dread(dataset, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out) < 0)
    FailAt(dataset, StrCat("cannot read"));
}

void ReadRows(hid_t dataset, hid_t type, hsize_t first, hsize_t count, void* out) {
  std::vector<hsize_t> dims = Dims(dataset);
  if (dims.empty() || first + count > dims[0]) {
    FailAt(dataset, StrCat("rows ", first, "-", first + count, " lie outside its ",
                           dims.empty() ? 0 : dims[0], " rows"));
  }
  Handle file_space(H5Dget_space(dataset));
  std::vector<hsize_t> start(dims.size(), 0), cnt = dims;
  start[0] = first;
  cnt[0] = count;
  Check(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, start.data(), nullptr, cnt.data(),
                            nullptr),
        "hyperslab");
  Handle mem(H5Screate_simple(static_cast<int>(cnt.size()), cnt.data(), nullptr));
  if (H5Dread(dataset, type, mem.get(), file_space.get(), H5P_DEFAULT, out) < 0) {
    FailAt(dataset, StrCat("cannot read row", count == 1 ? " " : "s ", first,
                           count == 1 ? "" : StrCat("-", first + count - 1)));
  }
}

size_t Deflate(const void* data, size_t size, int level, std::vector<uint8_t>* out) {
  struct Freer {
    void operator()(libdeflate_compressor* c) const { libdeflate_free_compressor(c); }
  };
  thread_local std::unique_ptr<libdeflate_compressor, Freer> comp;
  thread_local int comp_level = -1;
  if (!comp || comp_level != level) {
    comp.reset(libdeflate_alloc_compressor(level));
    comp_level = level;
    if (!comp) throw Error(kComponent, StrCat("libdeflate cannot compress at level ", level));
  }
  const size_t bound = libdeflate_zlib_compress_bound(comp.get(), size);
  if (out->size() < bound) out->resize(bound);  // grown, never shrunk: no fill per chunk
  const size_t n = libdeflate_zlib_compress(comp.get(), data, size, out->data(), out->size());
  if (n == 0) throw Error(kComponent, "libdeflate: compression failed");
  return n;
}

}  // namespace avd::dataset::h5
