// A thin layer over the HDF5 C library for the dataset files: RAII handles, attributes,
// chunked deflate datasets whose chunks WriteChunk deflates in the calling (worker) thread
// (libdeflate) and writes directly, and deterministic files (no object timestamps), so that the
// same inputs give byte-identical files. Everything stays readable with plain h5py.
#pragma once

#include <hdf5.h>

#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace avd::dataset::h5 {

// An hid_t that closes itself with the right H5*close.
class Handle {
 public:
  Handle() = default;
  explicit Handle(hid_t id) : id_(id) {}
  ~Handle() { Reset(); }
  Handle(Handle&& o) noexcept : id_(o.id_) { o.id_ = H5I_INVALID_HID; }
  Handle& operator=(Handle&& o) noexcept {
    if (this != &o) {
      Reset();
      id_ = o.id_;
      o.id_ = H5I_INVALID_HID;
    }
    return *this;
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  hid_t get() const { return id_; }
  explicit operator bool() const { return id_ >= 0; }
  void Reset();

 private:
  hid_t id_ = H5I_INVALID_HID;
};

// HDF5 prints its own error stacks; we turn failures into avd::Error instead.
void SilenceErrors();

Handle CreateFile(const std::filesystem::path& path);  // truncates
Handle OpenFile(const std::filesystem::path& path, bool writable = false);
Handle CreateGroup(hid_t loc, const std::string& name);
Handle OpenGroup(hid_t loc, const std::string& name);
Handle OpenDataset(hid_t loc, const std::string& name);
bool Exists(hid_t loc, const std::string& name);

// A fixed-size string type of `bytes` bytes, null-terminated (table columns such as /events'
// `sequence`: h5py reads them as bytes).
Handle FixedString(size_t bytes);

// Attributes (scalars, strings as variable-length UTF-8, double arrays).
void SetAttr(hid_t obj, const std::string& name, double v);
void SetAttr(hid_t obj, const std::string& name, int64_t v);
void SetAttr(hid_t obj, const std::string& name, const std::string& v);
void SetAttr(hid_t obj, const std::string& name, const std::vector<double>& v);
// A JSON value as the attribute that holds it: string, integer (booleans 0/1), double, a double
// array; null as NaN. Objects and other arrays are not attributes and are skipped.
void SetJsonAttr(hid_t obj, const std::string& name, const nlohmann::json& v);
double GetAttrDouble(hid_t obj, const std::string& name);
int64_t GetAttrInt(hid_t obj, const std::string& name);
std::string GetAttrString(hid_t obj, const std::string& name);
bool HasAttr(hid_t obj, const std::string& name);

// A chunked dataset of `type` (H5T_NATIVE_UINT8, ...) and `dims`, deflate-filtered at `level`
// (0 = stored raw). Chunks are written whole with WriteChunk.
Handle CreateChunked(hid_t loc, const std::string& name, hid_t type,
                     const std::vector<hsize_t>& dims, const std::vector<hsize_t>& chunk,
                     int deflate_level);
// Writes one whole chunk at `offset` (element coordinates): `bytes` of raw data, deflated here at
// `level` (the dataset's filter level; 0: stored raw).
void WriteChunk(hid_t dataset, const std::vector<hsize_t>& offset, const void* data, size_t bytes,
                int level);
// Copies the chunk stored at `from` (element coordinates) of `src` to `to` of `dst` as it is
// stored, compressed, with its filter mask: the bytes WriteChunk of the same data stores, without
// inflating and deflating again (shard merges). Throws when `src` has no chunk there.
void CopyChunk(hid_t src, const std::vector<hsize_t>& from, hid_t dst,
               const std::vector<hsize_t>& to);
// A float32 [n] dataset in chunks of up to 64K samples (the last zero-padded to the chunk size),
// deflated at `level`: the shape of every audio track of the dataset.
void WriteFloats(hid_t loc, const std::string& name, const std::vector<float>& v, int level);
// A one-dimensional table of `n` records of `type` written in one go, chunked (up to 16K records a
// chunk) and deflated at `level` through HDF5's own filter: large index tables (pairs) whose
// fixed-size string columns are mostly padding.
void WriteTable(hid_t loc, const std::string& name, hid_t type, hsize_t n, const void* data,
                int level);
// A small contiguous dataset written in one go.
void WriteSmall(hid_t loc, const std::string& name, hid_t type, const std::vector<hsize_t>& dims,
                const void* data);

// Copies `name` (dataset or group, with attributes and raw chunks) from one file to another.
void Copy(hid_t src_loc, const std::string& name, hid_t dst_loc, const std::string& dst_name);

std::vector<hsize_t> Dims(hid_t dataset);
// Reads a whole dataset as `type` into `out` (sized by the caller from Dims()).
void ReadAll(hid_t dataset, hid_t type, void* out);
// Row i of a [T, ...] uint8 dataset stored a chunk per row (a frame, a mask, a patch), `bytes`
// long: a direct chunk read inflated with libdeflate (several times faster than HDF5's zlib
// path), or a plain hyperslab read when the layout is different. `where` names it in errors.
void ReadFrame(hid_t ds, hsize_t i, size_t bytes, uint8_t* out, const std::string& where);
// Samples [first, first + count) of a one-dimensional float32 dataset chunked as WriteFloats
// writes it (an audio track): only the chunks that hold them, each a direct chunk read inflated
// with libdeflate (HDF5's zlib path takes 2-3 times longer); a plain hyperslab read otherwise.
void ReadFloatRange(hid_t ds, hsize_t first, hsize_t count, float* out, const std::string& where);
// Reads rows [first, first + count) along dimension 0.
void ReadRows(hid_t dataset, hid_t type, hsize_t first, hsize_t count, void* out);

// Writes everything of `file` to disk and throws, naming `path` and the free space, when that
// fails (a full disk): HDF5 reports such a failure only here or when the file closes, where no
// one checks, and a file cut short must never be renamed into place.
void FlushFile(hid_t file, const std::filesystem::path& path);

// zlib-framed deflate of `data` (what HDF5's deflate filter stores), via libdeflate, into the
// front of *out (grown when too small, never shrunk); returns the compressed size.
size_t Deflate(const void* data, size_t size, int level, std::vector<uint8_t>* out);

}  // namespace avd::dataset::h5
