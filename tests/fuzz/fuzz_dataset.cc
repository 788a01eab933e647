// The dataset reader, avd::dataset::SplitReader, on split files whose content the fuzz input
// decides. Raw bytes fuzzed as HDF5 mostly find bugs inside libhdf5 1.10, which we cannot fix;
// here the input picks what a small, valid HDF5 file holds (docs/dataset.md's layout and the
// ways off it: ranks, dims, chunking, filters, PTS with NaN or going back, attributes missing or
// of another type, the events table or not). The target writes that file with the HDF5 C API
// and reads it back through every SplitReader call. One input in four also flips bytes inside
// the stored chunks of video and masks (found with H5Dget_chunk_info): what the reader's
// libdeflate path meets in a damaged file.
//
// Every choice reads one byte; past the input's end each is 0, which always means "as
// avd-build writes it", so the empty input is a well-formed one-sequence split.
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "fuzz_support.h"
#include "libavd/dataset/event_record.h"
#include "libavd/dataset/h5.h"
#include "libavd/dataset/reader.h"

namespace {
namespace h5 = avd::dataset::h5;
using h5::Handle;

class Choices {
 public:
  Choices(const uint8_t* data, size_t size) : data_(data), size_(size) {}
  uint8_t Byte() { return pos_ < size_ ? data_[pos_++] : 0; }
  unsigned Pick(unsigned n) { return Byte() % n; }
  uint16_t U16() {
    const unsigned low = Byte();  // one statement each: the order bytes are read is fixed
    return static_cast<uint16_t>(low | Byte() << 8);
  }
  double Double() {
    uint64_t u = 0;
    for (int k = 0; k < 8; ++k) u |= static_cast<uint64_t>(Byte()) << (8 * k);
    double v;
    std::memcpy(&v, &u, sizeof v);
    return v;
  }

 private:
  const uint8_t* data_;
  size_t size_;
  size_t pos_ = 0;
};

hid_t Ok(hid_t id, const char* what) {
  if (id < 0) throw avd::Error("fuzz.dataset", std::string("writing the input file: ") + what);
  return id;
}

// A dataspace of `dims`: scalar for an empty list, or H5S_NULL (no elements at all).
Handle Space(const std::vector<hsize_t>& dims, bool null_space = false) {
  if (null_space) return Handle(Ok(H5Screate(H5S_NULL), "H5Screate"));
  if (dims.empty()) return Handle(Ok(H5Screate(H5S_SCALAR), "H5Screate"));
  return Handle(Ok(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr),
                   "H5Screate_simple"));
}

size_t Elements(const std::vector<hsize_t>& dims) {
  size_t n = 1;
  for (hsize_t d : dims) n *= static_cast<size_t>(d);
  return n;
}

// Shapes off the [T, ...] layout avd-build writes, picked by one byte (0: `dims` itself).
std::vector<hsize_t> Shape(Choices& in, std::vector<hsize_t> dims, bool* null_space) {
  switch (in.Pick(16)) {
    case 12:
      return {};  // scalar
    case 13:
      *null_space = true;
      return {};
    case 14:
      dims.pop_back();
      return dims;  // one rank less
    case 15:
      dims.push_back(1);
      return dims;  // one rank more
    default:
      return dims;
  }
}

// How a uint8 [T, ...] dataset is stored. 0-3: a chunk a frame, deflated by the library's
// WriteChunk (avd-build's layout); 4: a chunk a frame, stored raw with the deflate filter
// skipped; 5: contiguous; 6: other chunk shapes, written by HDF5 itself; 7: a chunk a frame
// written directly with a size and filter mask from the input, possibly wrong.
void WriteUint8(Choices& in, hid_t loc, const char* name, const std::vector<hsize_t>& dims,
                bool null_space, const std::vector<uint8_t>& data) {
  const unsigned layout = in.Pick(8);
  const bool chunkable = !dims.empty() && Elements(dims) > 0;
  if (layout == 5 || !chunkable) {
    Handle space = Space(dims, null_space);
    Handle ds(Ok(
        H5Dcreate2(loc, name, H5T_NATIVE_UINT8, space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
        name));
    if (!null_space && Elements(dims) > 0) {
      Ok(H5Dwrite(ds.get(), H5T_NATIVE_UINT8, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()), name);
    }
    return;
  }
  std::vector<hsize_t> chunk = dims;
  chunk[0] = 1;
  if (layout == 6) {
    for (size_t k = 0; k < chunk.size(); ++k) {
      chunk[k] = 1 + in.Pick(static_cast<unsigned>(dims[k]));
    }
  }
  Handle ds = h5::CreateChunked(loc, name, H5T_NATIVE_UINT8, dims, chunk,
                                layout == 6 && in.Pick(2) ? 0 : 1);
  if (layout == 6) {
    Ok(H5Dwrite(ds.get(), H5T_NATIVE_UINT8, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()), name);
    return;
  }
  const size_t frame = Elements(dims) / dims[0];
  for (hsize_t i = 0; i < dims[0]; ++i) {
    std::vector<hsize_t> offset(dims.size(), 0);
    offset[0] = i;
    const uint8_t* bytes = data.data() + i * frame;
    if (layout == 7) {
      // A stored size 16 bytes short of the frame to 7 past it, deflated or not.
      const int64_t delta = static_cast<int64_t>(in.Pick(24)) - 16;
      const size_t size =
          static_cast<size_t>(std::max<int64_t>(1, static_cast<int64_t>(frame) + delta));
      std::vector<uint8_t> raw(std::max(size, frame), in.Byte());
      std::memcpy(raw.data(), bytes, std::min(size, frame));
      Ok(H5Dwrite_chunk(ds.get(), H5P_DEFAULT, in.Pick(2), offset.data(), size, raw.data()),
         "H5Dwrite_chunk");
    } else {
      h5::WriteChunk(ds.get(), offset, bytes, frame, layout == 4 ? 0 : 1);
    }
  }
}

// A small numeric dataset of `type` written in one go (video_pts, audio).
void WriteNumbers(hid_t loc, const char* name, hid_t type, const std::vector<hsize_t>& dims,
                  bool null_space, const void* data) {
  Handle space = Space(dims, null_space);
  Handle ds(
      Ok(H5Dcreate2(loc, name, type, space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), name));
  if (!null_space && Elements(dims) > 0)
    Ok(H5Dwrite(ds.get(), type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), name);
}

// An attribute `name` of a type picked by the input: a number, a string, an array, or a type the
// reader does not expect for that name.
void WriteAttr(Choices& in, hid_t obj, const std::string& name, double value) {
  switch (in.Pick(8)) {
    case 0:
      h5::SetAttr(obj, name, value);
      break;
    case 1:
      h5::SetAttr(obj, name, static_cast<int64_t>(in.Byte()) - 1);
      break;
    case 2: {
      const unsigned length = in.Pick(6);
      h5::SetAttr(obj, name, std::string(length, static_cast<char>('a' + in.Pick(26))));
      break;
    }
    case 3:
      h5::SetAttr(obj, name, std::vector<double>(in.Pick(4), value));
      break;
    case 4: {  // an integer array where the reader reads one int64
      const int64_t v[3] = {1, 2, 3};
      const hsize_t n = 2 + in.Pick(2);
      Handle s = Space({n});
      Handle a(
          Ok(H5Acreate2(obj, name.c_str(), H5T_NATIVE_INT64, s.get(), H5P_DEFAULT, H5P_DEFAULT),
             "attr"));
      Ok(H5Awrite(a.get(), H5T_NATIVE_INT64, v), "attr");
      break;
    }
    case 5: {  // a fixed-length string (h5py writes these for numpy bytes)
      Handle t(Ok(H5Tcopy(H5T_C_S1), "H5Tcopy"));
      Ok(H5Tset_size(t.get(), 4), "H5Tset_size");
      Handle s = Space({});
      Handle a(
          Ok(H5Acreate2(obj, name.c_str(), t.get(), s.get(), H5P_DEFAULT, H5P_DEFAULT), "attr"));
      Ok(H5Awrite(a.get(), t.get(), "abcd"), "attr");
      break;
    }
    case 6: {  // a string array where the reader reads one string
      const char* v[2] = {"a", "b"};
      Handle t(Ok(H5Tcopy(H5T_C_S1), "H5Tcopy"));
      Ok(H5Tset_size(t.get(), H5T_VARIABLE), "H5Tset_size");
      Handle s = Space({2});
      Handle a(
          Ok(H5Acreate2(obj, name.c_str(), t.get(), s.get(), H5P_DEFAULT, H5P_DEFAULT), "attr"));
      Ok(H5Awrite(a.get(), t.get(), v), "attr");
      break;
    }
    case 7: {  // no value at all
      Handle s = Space({}, /*null_space=*/true);
      Handle a(
          Ok(H5Acreate2(obj, name.c_str(), H5T_NATIVE_DOUBLE, s.get(), H5P_DEFAULT, H5P_DEFAULT),
             "attr"));
      break;
    }
  }
}

// PTS as the input likes them: 0: 240 fps from 0; 1: a NaN; 2: going back; 3: infinite;
// 4: raw doubles from the input.
std::vector<double> Pts(Choices& in, size_t n) {
  const unsigned kind = in.Pick(5);
  std::vector<double> pts(n);
  for (size_t i = 0; i < n; ++i) pts[i] = static_cast<double>(i) / 240.0;
  if (n == 0) return pts;
  const size_t at = in.Pick(static_cast<unsigned>(n));
  if (kind == 1) pts[at] = std::numeric_limits<double>::quiet_NaN();
  if (kind == 2) std::reverse(pts.begin(), pts.end());
  if (kind == 3) pts[at] = -std::numeric_limits<double>::infinity();
  if (kind == 4) {
    for (double& p : pts) p = in.Double();
  }
  return pts;
}

void WriteSequence(Choices& in, hid_t sequences, const std::string& id) {
  Handle g = h5::CreateGroup(sequences, id);
  const uint8_t frames = in.Byte();
  const hsize_t t = frames == 255 ? 0 : 1 + frames % 3;
  const hsize_t h = 1 + in.Pick(8), w = 1 + in.Pick(8);
  // Attributes: the ones the reader uses, each of the usual type (0) or another.
  const struct {
    const char* name;
    double value;
  } attrs[] = {{"audio_t0_s", -0.021}, {"audio_rate", 48000}, {"frames", double(t)},
               {"width", double(w)},   {"height", double(h)}, {"has_masks", 1},
               {"material", 0},        {"range_m", 12.5}};
  for (const auto& a : attrs) {
    const unsigned how = in.Pick(4);  // 0-1 the usual type, 2 another, 3 missing
    if (how == 3) continue;
    if (how == 2) {
      WriteAttr(in, g.get(), a.name, a.value);
    } else if (std::string(a.name) == "material") {
      h5::SetAttr(g.get(), a.name, std::string("wood"));
    } else if (std::string(a.name) == "audio_t0_s" || std::string(a.name) == "range_m") {
      h5::SetAttr(g.get(), a.name, a.value);
    } else {
      h5::SetAttr(g.get(), a.name, static_cast<int64_t>(a.value));
    }
  }
  const uint8_t seed = in.Byte();
  auto pattern = [&](size_t n) {
    std::vector<uint8_t> v(n);
    for (size_t i = 0; i < n; ++i) v[i] = static_cast<uint8_t>(seed + i * 7 + (i >> 5));
    return v;
  };
  if (in.Pick(8) != 7) {  // video (7: none)
    bool null_space = false;
    const std::vector<hsize_t> dims = Shape(in, {t, h, w, in.Pick(8) == 7 ? 1u : 3u}, &null_space);
    WriteUint8(in, g.get(), "video", dims, null_space, pattern(Elements(dims)));
  }
  if (in.Pick(8) != 7) {  // video_pts
    bool null_space = false;
    const hsize_t n = in.Pick(8) == 7 ? t + 1 : t;
    const std::vector<hsize_t> dims = Shape(in, {n}, &null_space);
    const std::vector<double> pts = Pts(in, std::max<size_t>(1, Elements(dims)));
    WriteNumbers(g.get(), "video_pts", H5T_NATIVE_DOUBLE, dims, null_space, pts.data());
  }
  if (in.Pick(8) != 7) {  // audio: float32 as written, or int16 (a WAV's samples)
    bool null_space = false;
    const std::vector<hsize_t> dims = Shape(in, {in.Pick(64)}, &null_space);
    const std::vector<float> audio(std::max<size_t>(1, Elements(dims)), 0.25f);
    const std::vector<int16_t> pcm(audio.size(), 8192);
    if (in.Pick(8) == 7) {
      WriteNumbers(g.get(), "audio", H5T_NATIVE_INT16, dims, null_space, pcm.data());
    } else {
      WriteNumbers(g.get(), "audio", H5T_NATIVE_FLOAT, dims, null_space, audio.data());
    }
  }
  if (in.Pick(4) != 3) {  // masks (3: none, a real session's clip)
    bool null_space = false;
    const std::vector<hsize_t> dims = Shape(in, {t, h, w}, &null_space);
    std::vector<uint8_t> m = pattern(Elements(dims));
    for (uint8_t& v : m) v &= 1;
    WriteUint8(in, g.get(), "masks", dims, null_space, m);
  }
}

// The /events table: 0-4 avd-build's rows; 5 none; 6 a file from before the `visible` column;
// 7 a table of another type or shape.
void WriteEvents(Choices& in, hid_t file, const std::vector<std::string>& ids) {
  const unsigned kind = in.Pick(8);
  if (kind == 5) return;
  std::vector<avd::dataset::EventRow> rows(in.Pick(4));
  for (avd::dataset::EventRow& r : rows) {
    std::memset(&r, 0, sizeof r);
    const std::string id = ids.empty() || in.Pick(4) == 3
                               ? std::string(96, 'x')
                               : ids[in.Pick(static_cast<unsigned>(ids.size()))];
    std::memcpy(r.sequence, id.data(), std::min(id.size(), sizeof r.sequence));  // 96 chars: no NUL
    r.event = in.Byte();
    r.truth = in.Byte();
    r.t_video_s = in.Double();
    r.t_audio_s = in.Double();
    r.frame_e = static_cast<int8_t>(in.Byte());
    r.frame_s = r.frame_e + 1;
    r.range_m = in.Double();
    r.bbox_x = static_cast<int8_t>(in.Byte());
    r.bbox_y = static_cast<int8_t>(in.Byte());
    r.bbox_w = static_cast<int8_t>(in.Byte());
    r.bbox_h = static_cast<int8_t>(in.Byte());
    std::memset(r.material, 'm', sizeof r.material);  // not NUL-terminated either
    std::memcpy(r.object, "ball", 5);
    r.audible = in.Byte();
    r.visible = in.Byte();
  }
  const Handle row_type = avd::dataset::EventRowType();
  if (kind == 6) {
    // The same compound without `visible`: HDF5 matches members by name.
    Handle old_type(Ok(H5Tcreate(H5T_COMPOUND, sizeof(avd::dataset::EventRow)), "H5Tcreate"));
    for (int k = 0; k < H5Tget_nmembers(row_type.get()); ++k) {
      char* name = H5Tget_member_name(row_type.get(), static_cast<unsigned>(k));
      Handle mt(H5Tget_member_type(row_type.get(), static_cast<unsigned>(k)));
      if (std::string(name) != "visible") {
        H5Tinsert(old_type.get(), name,
                  H5Tget_member_offset(row_type.get(), static_cast<unsigned>(k)), mt.get());
      }
      H5free_memory(name);
    }
    Handle space = Space({rows.size()});
    Handle ds(Ok(H5Dcreate2(file, "events", old_type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT,
                            H5P_DEFAULT),
                 "events"));
    if (!rows.empty())
      Ok(H5Dwrite(ds.get(), row_type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, rows.data()), "events");
    return;
  }
  if (kind == 7) {
    const unsigned how = in.Pick(3);
    if (how == 0) {  // numbers, not rows
      const std::vector<double> v(4, 1.0);
      WriteNumbers(file, "events", H5T_NATIVE_DOUBLE, {4}, false, v.data());
    } else {  // a scalar row, or rows of rank 2
      rows.resize(2);
      const std::vector<hsize_t> dims =
          how == 1 ? std::vector<hsize_t>{} : std::vector<hsize_t>{1, 2};
      WriteNumbers(file, "events", row_type.get(), dims, false, rows.data());
    }
    return;
  }
  WriteNumbers(file, "events", row_type.get(), {rows.size()}, false, rows.data());
}

// Where the stored chunks of `name` lie in the file, as {address, size}.
void ChunksOf(hid_t group, const char* name, std::vector<std::pair<haddr_t, hsize_t>>* out) {
  if (!h5::Exists(group, name)) return;
  Handle ds(H5Dopen2(group, name, H5P_DEFAULT));
  Handle space(H5Dget_space(ds.get()));
  hsize_t n = 0;
  if (!ds || !space || H5Dget_num_chunks(ds.get(), space.get(), &n) < 0) return;  // not chunked
  for (hsize_t k = 0; k < n; ++k) {
    hsize_t offset[8] = {};
    unsigned mask = 0;
    haddr_t addr = 0;
    hsize_t size = 0;
    if (H5Dget_chunk_info(ds.get(), space.get(), k, offset, &mask, &addr, &size) >= 0 && size > 0) {
      out->emplace_back(addr, size);
    }
  }
}

// Writes the split file; returns the chunks a corrupting input may flip bytes in.
std::vector<std::pair<haddr_t, hsize_t>> WriteSplit(Choices& in,
                                                    const std::filesystem::path& path) {
  Handle f = h5::CreateFile(path);
  switch (in.Pick(8)) {
    case 5:
      break;  // no format attribute
    case 6:
      h5::SetAttr(f.get(), "format", std::string("avd-cache"));
      break;
    case 7:
      h5::SetAttr(f.get(), "format", int64_t{1});
      break;
    default:
      h5::SetAttr(f.get(), "format", std::string("avd-dataset"));
  }
  h5::SetAttr(f.get(), "version", int64_t{1});
  h5::SetAttr(f.get(), "split", std::string("train"));
  std::vector<std::string> ids;
  std::vector<std::pair<haddr_t, hsize_t>> chunks;
  if (in.Pick(16) != 15) {  // 15: no /sequences group
    Handle seqs = h5::CreateGroup(f.get(), "sequences");
    const unsigned n = in.Pick(3) == 2 ? 0 : 1 + in.Pick(2);
    for (unsigned i = 0; i < n; ++i) {
      ids.push_back("synth-seed1.clip_00" + std::to_string(i));
      WriteSequence(in, seqs.get(), ids.back());
      Handle g = h5::OpenGroup(seqs.get(), ids.back());
      ChunksOf(g.get(), "video", &chunks);
      ChunksOf(g.get(), "masks", &chunks);
    }
  }
  WriteEvents(in, f.get(), ids);
  h5::FlushFile(f.get(), path);
  return chunks;
}

// XORs input bytes into the stored chunks (their deflate streams or raw frames).
void FlipChunkBytes(Choices& in, const std::filesystem::path& path,
                    const std::vector<std::pair<haddr_t, hsize_t>>& chunks) {
  if (chunks.empty()) return;
  std::fstream file(path, std::ios::in | std::ios::out | std::ios::binary);
  for (unsigned k = 1 + in.Pick(8); k > 0; --k) {
    const auto& [addr, size] = chunks[in.Pick(static_cast<unsigned>(chunks.size()))];
    const auto at = static_cast<std::streamoff>(addr + in.U16() % size);
    char c = 0;
    file.seekg(at);
    file.get(c);
    file.seekp(at);
    file.put(static_cast<char>(c ^ (in.Byte() | 1)));
  }
}

void ReadSplit(const std::filesystem::path& dir) {
  using avd::fuzz::Expect;
  using avd::fuzz::Guarded;
  const avd::dataset::SplitReader reader(dir, "train");
  for (const std::string& id : reader.ids()) {
    Guarded([&] { (void)reader.Attrs(id); });
    Guarded([&] { (void)reader.Pts(id); });
    Guarded([&] {
      const avd::dataset::SequenceData s = reader.Read(id, /*frames=*/true, /*masks=*/true);
      for (const cv::Mat& f : s.frames_rgb)
        Expect(f.type() == CV_8UC3, "a frame that is not CV_8UC3");
      for (const cv::Mat& m : s.masks) Expect(m.type() == CV_8U, "a mask that is not CV_8U");
    });
    Guarded([&] {
      for (const auto& [i, m] : reader.Masks(id, -1, 1))
        Expect(i >= 0 && i <= 1 && m.type() == CV_8U, "Masks() out of range");
    });
  }
  Guarded([&] { (void)reader.Events(); });
  Guarded([&] { (void)reader.Read("no-such-sequence"); });
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::filesystem::path dir = [] {
    const std::filesystem::path d = avd::fuzz::ScratchDir() / "dataset";
    std::filesystem::create_directories(d);
    return d;
  }();
  const std::filesystem::path path = dir / "train.h5";
  Choices in(data, size);
  const bool corrupt = in.Pick(4) == 3;
  std::vector<std::pair<haddr_t, hsize_t>> chunks;
  // Writing can fail on a choice HDF5 refuses; that input then tests nothing, but is no finding.
  if (!avd::fuzz::Guarded([&] { chunks = WriteSplit(in, path); })) return 0;
  if (corrupt) FlipChunkBytes(in, path, chunks);
  avd::fuzz::Guarded([&] { ReadSplit(dir); });
  return 0;
}
