#include "libavd/dataset/reader.h"

#include <cmath>
#include <cstring>
#include <memory>

#include "libavd/core/error.h"
#include "libavd/core/json.h"
#include "libavd/dataset/delta.h"
#include "libavd/dataset/event_record.h"

namespace avd::dataset {
namespace {
constexpr const char* kComponent = "dataset.reader";
using nlohmann::json;

// An attribute of `n` values, as a JSON array.
template <class T>
json ArrayAttr(hid_t attr, hid_t mem_type, hssize_t n, const std::string& where, const char* name) {
  std::vector<T> v(static_cast<size_t>(std::max<hssize_t>(n, 0)));
  if (!v.empty() && H5Aread(attr, mem_type, v.data()) < 0) {
    throw Error(kComponent, StrCat(where, ": attribute ", name, ": cannot read its values"));
  }
  return v;
}

json ReadAttrs(hid_t obj, const std::string& where) {
  h5::SilenceErrors();
  json out = json::object();
  H5O_info_t info;
  H5Oget_info2(obj, &info, H5O_INFO_NUM_ATTRS);
  for (hsize_t i = 0; i < info.num_attrs; ++i) {
    h5::Handle a(H5Aopen_by_idx(obj, ".", H5_INDEX_NAME, H5_ITER_INC, i, H5P_DEFAULT, H5P_DEFAULT));
    if (!a) continue;
    char name[256] = {};
    H5Aget_name(a.get(), sizeof(name), name);
    h5::Handle type(H5Aget_type(a.get()));
    h5::Handle space(H5Aget_space(a.get()));
    const hssize_t n = H5Sget_simple_extent_npoints(space.get());
    switch (H5Tget_class(type.get())) {
      case H5T_STRING:
        if (n != 1)
          throw Error(kComponent, StrCat(where, ": attribute ", name,
                                         " is an array of strings, not one string"));
        out[name] = h5::GetAttrString(obj, name);
        break;
      case H5T_INTEGER:
        out[name] = n == 1 ? json(h5::GetAttrInt(obj, name))
                           : ArrayAttr<int64_t>(a.get(), H5T_NATIVE_INT64, n, where, name);
        break;
      case H5T_FLOAT:
        if (n == 1) {
          const double v = h5::GetAttrDouble(obj, name);
          out[name] = avd::json::NumberOrNull(v);
        } else {
          out[name] = ArrayAttr<double>(a.get(), H5T_NATIVE_DOUBLE, n, where, name);
        }
        break;
      default:
        break;
    }
  }
  return out;
}

}  // namespace

SplitReader::SplitReader(const std::filesystem::path& dir, const std::string& split)
    : path_(dir / (split + ".h5")) {
  std::error_code ec;
  if (!std::filesystem::exists(path_, ec)) {
    throw Error(kComponent, StrCat(path_.string(), ": no such split file (is ", dir.string(),
                                   " an avd-build dataset?)"));
  }
  file_ = h5::OpenFile(path_);
  if (!h5::HasAttr(file_.get(), "format") ||
      h5::GetAttrString(file_.get(), "format") != "avd-dataset") {
    throw Error(kComponent, StrCat(path_.string(),
                                   ": not an AVD dataset file (no format=avd-dataset attribute)"));
  }
  h5::Handle g = h5::OpenGroup(file_.get(), "sequences");
  H5G_info_t info;
  H5Gget_info(g.get(), &info);
  for (hsize_t i = 0; i < info.nlinks; ++i) {
    char name[512] = {};
    H5Lget_name_by_idx(g.get(), ".", H5_INDEX_NAME, H5_ITER_INC, i, name, sizeof(name),
                       H5P_DEFAULT);
    ids_.emplace_back(name);
  }
}

json SplitReader::Attrs(const std::string& id) const {
  h5::Handle g = h5::OpenGroup(file_.get(), "sequences/" + id);
  return ReadAttrs(g.get(), StrCat(path_.string(), ": sequence ", id));
}

namespace {
// Every timestamp of the sequence, checked: the pipeline trusts them to be real and increasing.
std::vector<double> ReadPts(hid_t group, const std::string& where) {
  h5::Handle pts = h5::OpenDataset(group, "video_pts");
  const auto d = h5::Dims(pts.get());
  if (d.size() != 1) throw Error(kComponent, StrCat(where, ": video_pts is not one-dimensional"));
  std::vector<double> out(d[0]);
  if (!out.empty()) h5::ReadAll(pts.get(), H5T_NATIVE_DOUBLE, out.data());
  for (size_t i = 0; i < out.size(); ++i) {
    if (!std::isfinite(out[i]))
      throw Error(kComponent, StrCat(where, ": video_pts[", i, "] is not a number (", out[i], ")"));
    if (i > 0 && !(out[i] > out[i - 1])) {
      throw Error(kComponent,
                  StrCat(where, ": video_pts[", i, "] = ", out[i], " s is not after video_pts[",
                         i - 1, "] = ", out[i - 1], " s (timestamps must increase)"));
    }
  }
  return out;
}

// The [T, H, W(, 3)] shape of a frames dataset, checked against the timestamps and a size that
// can be held in memory.
std::vector<hsize_t> FrameDims(hid_t ds, const char* name, size_t channels, size_t frames,
                               const std::string& where) {
  auto d = h5::Dims(ds);
  const size_t rank = channels == 1 ? 3 : 4;
  if (d.size() != rank || (rank == 4 && d[3] != channels)) {
    throw Error(kComponent,
                StrCat(where, ": ", name, " is not [T, H, W", rank == 4 ? ", 3" : "", "]"));
  }
  if (d[0] != frames)
    throw Error(kComponent,
                StrCat(where, ": ", name, " has ", d[0], " frames but video_pts has ", frames));
  if (d[1] == 0 || d[2] == 0 || d[1] > 16384 || d[2] > 16384) {
    throw Error(kComponent,
                StrCat(where, ": ", name, " frames are ", d[2], "x", d[1], " (1 to 16384 a side)"));
  }
  if (d[0] * d[1] * d[2] * channels > (uint64_t{32} << 30)) {
    throw Error(kComponent, StrCat(where, ": ", name, " is ", (d[0] * d[1] * d[2] * channels) >> 30,
                                   " GiB: too large to read whole"));
  }
  return d;
}
}  // namespace

std::vector<double> SplitReader::Pts(const std::string& id) const {
  h5::Handle g = h5::OpenGroup(file_.get(), "sequences/" + id);
  return ReadPts(g.get(), StrCat(path_.string(), ": sequence ", id));
}

SplitReader::AudioSpan SplitReader::Audio(const std::string& id, double from_s, double to_s) const {
  AudioSpan span;
  auto cut = [&](int64_t n, double t0, int rate) {  // [a, b) of n samples from t0 at rate
    const auto at = [&](double t) {
      return std::clamp<int64_t>(std::llround((t - t0) * rate), 0, n);
    };
    span.t0_s = t0 + static_cast<double>(at(from_s)) / rate;
    span.rate = rate;
    return std::pair{at(from_s), std::max(at(from_s), at(to_s))};
  };
  if (IsDelta(id)) {
    const SequenceData s = Read(id, false, false);
    const auto [a, b] = cut(static_cast<int64_t>(s.audio.size()), s.audio_t0_s, s.audio_rate);
    span.samples.assign(s.audio.begin() + a, s.audio.begin() + b);
    return span;
  }
  const std::string where = StrCat(path_.string(), ": sequence ", id);
  h5::Handle g = h5::OpenGroup(file_.get(), "sequences/" + id);
  const double t0 =
      h5::HasAttr(g.get(), "audio_t0_s") ? h5::GetAttrDouble(g.get(), "audio_t0_s") : 0;
  const int rate = h5::HasAttr(g.get(), "audio_rate")
                       ? static_cast<int>(h5::GetAttrInt(g.get(), "audio_rate"))
                       : 48000;
  h5::Handle a = h5::OpenDataset(g.get(), "audio");
  const auto d = h5::Dims(a.get());
  if (d.size() != 1 || rate <= 0)
    throw Error(kComponent, StrCat(where, ": audio is not one-dimensional (mono samples)"));
  const auto [lo, hi] = cut(static_cast<int64_t>(d[0]), t0, rate);
  span.samples.resize(static_cast<size_t>(hi - lo));
  h5::ReadFloatRange(a.get(), static_cast<hsize_t>(lo), static_cast<hsize_t>(hi - lo),
                     span.samples.data(), where + ": audio");
  return span;
}

std::map<int, cv::Mat> SplitReader::Masks(const std::string& id, int first, int last) const {
  std::map<int, cv::Mat> out;
  h5::Handle g = h5::OpenGroup(file_.get(), "sequences/" + id);
  if (IsDelta(id)) {
    const std::string where = StrCat(path_.string(), ": sequence ", id);
    const Base b = BaseOf(id, ReadAttrs(g.get(), where));
    out = b.reader->Masks(b.id, first, last);
    const Delta d = ReadDelta(g.get(), where);
    for (auto& [k, m] : out) ComposeMask(d, k, &m);
    return out;
  }
  if (!h5::Exists(g.get(), "masks")) return out;
  h5::Handle m = h5::OpenDataset(g.get(), "masks");
  const auto d = h5::Dims(m.get());
  if (d.size() != 3 || d[1] == 0 || d[2] == 0 || d[1] > 16384 || d[2] > 16384) {
    throw Error(kComponent, StrCat(path_.string(), ": sequence ", id,
                                   ": masks is not [T, H, W] of 1 to 16384 a side"));
  }
  for (int i = std::max(0, first); i <= last && static_cast<hsize_t>(i) < d[0]; ++i) {
    cv::Mat f(static_cast<int>(d[1]), static_cast<int>(d[2]), CV_8U);
    h5::ReadFrame(m.get(), static_cast<hsize_t>(i), f.total(), f.data,
                  StrCat(path_.string(), ": sequence ", id, ": masks"));
    out.emplace(i, f);
  }
  return out;
}

std::map<int, cv::Mat> SplitReader::Frames(const std::string& id, int first, int last) const {
  std::map<int, cv::Mat> out;
  const std::string where = StrCat(path_.string(), ": sequence ", id);
  h5::Handle g = h5::OpenGroup(file_.get(), "sequences/" + id);
  if (IsDelta(id)) {
    const Base b = BaseOf(id, ReadAttrs(g.get(), where));
    out = b.reader->Frames(b.id, first, last);
    const Delta d = ReadDelta(g.get(), where);
    for (auto& [k, f] : out) ComposeFrame(d, k, &f);
    return out;
  }
  h5::Handle v = h5::OpenDataset(g.get(), "video");
  const auto d = FrameDims(v.get(), "video", 3, ReadPts(g.get(), where).size(), where);
  for (int i = std::max(0, first); i <= last && static_cast<hsize_t>(i) < d[0]; ++i) {
    cv::Mat f(static_cast<int>(d[1]), static_cast<int>(d[2]), CV_8UC3);
    h5::ReadFrame(v.get(), static_cast<hsize_t>(i), f.total() * 3, f.data, where + ": video");
    out.emplace(i, f);
  }
  return out;
}

namespace {
// The composite rule of dataset/delta.h over the base sequence `base` (read whole as asked).
void ComposeSequence(SequenceData base, const Delta& d, const std::string& where, SequenceData* s) {
  if (base.pts_s.size() != s->pts_s.size()) {
    throw Error(kComponent, StrCat(where, ": ", s->pts_s.size(), " frames but its base ", base.id,
                                   " has ", base.pts_s.size()));
  }
  s->audio = std::move(base.audio);
  s->audio_t0_s = base.audio_t0_s;
  s->audio_rate = base.audio_rate;
  s->frames_rgb = std::move(base.frames_rgb);
  s->masks = std::move(base.masks);
  ComposeAll(d, &s->frames_rgb, &s->masks, &s->audio);
}
}  // namespace

void SplitReader::ComposeDelta(const Base& b, hid_t group, const std::string& where, bool frames,
                               bool masks, SequenceData* s) const {
  ComposeSequence(b.reader->Read(b.id, frames, masks), ReadDelta(group, where), where, s);
}

bool SplitReader::IsDelta(const std::string& id) const {
  h5::Handle g = h5::OpenGroup(file_.get(), "sequences/" + id);
  return h5::HasAttr(g.get(), "store") && h5::GetAttrString(g.get(), "store") == "delta";
}

std::string SplitReader::ContentSha256(const std::string& id) const {
  h5::Handle g = h5::OpenGroup(file_.get(), "sequences/" + id);
  return SequenceContentSha256(g.get(), StrCat(path_.string(), ": sequence ", id));
}

SplitReader::Base SplitReader::BaseOf(const std::string& id, const json& attrs) const {
  const std::string where = StrCat(path_.string(), ": sequence ", id);
  for (const char* key : {"base_file", "base_sequence", "base_sha256"}) {
    if (!attrs.contains(key) || !attrs[key].is_string())
      throw Error(kComponent, StrCat(where, ": a delta sequence without its ", key, " attribute"));
  }
  const std::filesystem::path file =
      (path_.parent_path() / attrs["base_file"].get<std::string>()).lexically_normal();
  const std::string base_id = attrs["base_sequence"];
  std::lock_guard<std::mutex> lock(bases_mu_);
  auto it = bases_.find(file);
  if (it == bases_.end()) {
    if (file.extension() != ".h5")
      throw Error(kComponent, StrCat(where, ": base_file ", file.string(), " is not a split file"));
    auto rd = std::make_unique<SplitReader>(file.parent_path(), file.stem().string());
    it = bases_.emplace(file, std::move(rd)).first;
  }
  const SplitReader* base = it->second.get();
  const std::string key = file.string() + "\n" + base_id;
  if (!verified_.count(key)) {
    if (base->IsDelta(base_id))
      throw Error(kComponent, StrCat(where, ": its base ", base_id, " is itself a delta"));
    h5::Handle g = h5::OpenGroup(base->file_.get(), "sequences/" + base_id);
    const std::string got = SequenceContentSha256(g.get(), StrCat(file.string(), ": ", base_id));
    if (got != attrs["base_sha256"].get<std::string>()) {
      throw Error(kComponent,
                  StrCat(where, ": its base ", base_id, " in ", file.string(),
                         " has changed since it was augmented (content SHA-256 ", got.substr(0, 16),
                         "..., recorded ", attrs["base_sha256"].get<std::string>().substr(0, 16),
                         "...): augment again from the dataset as it is now"));
    }
    verified_.insert(key);
  }
  return {base, base_id};
}

SequenceData SplitReader::Read(const std::string& id, bool frames, bool masks) const {
  SequenceData s;
  s.id = id;
  const std::string where = StrCat(path_.string(), ": sequence ", id);
  h5::Handle g = h5::OpenGroup(file_.get(), "sequences/" + id);
  s.attrs = ReadAttrs(g.get(), where);
  s.pts_s = ReadPts(g.get(), where);
  if (s.attrs.value("store", "") == "delta") {
    ComposeDelta(BaseOf(id, s.attrs), g.get(), where, frames, masks, &s);
    return s;
  }
  {
    h5::Handle a = h5::OpenDataset(g.get(), "audio");
    const auto d = h5::Dims(a.get());
    if (d.size() != 1)
      throw Error(kComponent, StrCat(where, ": audio is not one-dimensional (mono samples)"));
    s.audio.resize(d[0]);
    if (!s.audio.empty()) h5::ReadAll(a.get(), H5T_NATIVE_FLOAT, s.audio.data());
    const json& t0 = s.attrs.contains("audio_t0_s") ? s.attrs["audio_t0_s"] : json(0.0);
    const json& rate = s.attrs.contains("audio_rate") ? s.attrs["audio_rate"] : json(48000);
    if (!t0.is_number()) throw Error(kComponent, StrCat(where, ": audio_t0_s is not a number"));
    if (!rate.is_number_integer() || rate.get<int64_t>() < 1000 || rate.get<int64_t>() > 768000) {
      throw Error(kComponent,
                  StrCat(where, ": audio_rate ", rate.dump(), " is not a sample rate in Hz"));
    }
    s.audio_t0_s = t0.get<double>();
    s.audio_rate = static_cast<int>(rate.get<int64_t>());
  }
  if (frames) {
    h5::Handle v = h5::OpenDataset(g.get(), "video");
    const auto d = FrameDims(v.get(), "video", 3, s.pts_s.size(), where);
    s.frames_rgb.reserve(d[0]);
    for (hsize_t i = 0; i < d[0]; ++i) {
      cv::Mat f(static_cast<int>(d[1]), static_cast<int>(d[2]), CV_8UC3);
      h5::ReadFrame(v.get(), i, f.total() * 3, f.data, where + ": video");
      s.frames_rgb.push_back(f);
    }
  }
  if (masks && h5::Exists(g.get(), "masks")) {
    h5::Handle m = h5::OpenDataset(g.get(), "masks");
    const auto d = FrameDims(m.get(), "masks", 1, s.pts_s.size(), where);
    s.masks.reserve(d[0]);
    for (hsize_t i = 0; i < d[0]; ++i) {
      cv::Mat f(static_cast<int>(d[1]), static_cast<int>(d[2]), CV_8U);
      h5::ReadFrame(m.get(), i, f.total(), f.data, where + ": masks");
      s.masks.push_back(f);
    }
  }
  return s;
}

std::vector<EventRecord> SplitReader::Events() const {
  std::vector<EventRecord> out;
  if (!h5::Exists(file_.get(), "events")) return out;
  h5::Handle ds = h5::OpenDataset(file_.get(), "events");
  const auto dims = h5::Dims(ds.get());
  if (dims.size() != 1)
    throw Error(kComponent, StrCat(path_.string(), ": /events is not a one-dimensional table"));
  const h5::Handle type(H5Dget_type(ds.get()));
  if (H5Tget_class(type.get()) != H5T_COMPOUND)
    throw Error(kComponent, StrCat(path_.string(), ": /events is not a table of records"));
  const hsize_t n = dims[0];
  if (n == 0) return out;
  std::vector<EventRow> rows(n);
  h5::ReadAll(ds.get(), EventRowType().get(), rows.data());
  // Datasets written before the `visible` column: every event counts as in view (HDF5 leaves a
  // column the file lacks as the buffer had it, zeros).
  const h5::Handle file_type(H5Dget_type(ds.get()));
  if (H5Tget_member_index(file_type.get(), "visible") < 0) {
    for (EventRow& r : rows) r.visible = 1;
  }
  // ... and before `mask_label`: one object per sequence, labelled 1.
  if (H5Tget_member_index(file_type.get(), "mask_label") < 0) {
    for (EventRow& r : rows) r.mask_label = 1;
  }
  for (const EventRow& r : rows) out.push_back(FromRow(r));
  return out;
}

}  // namespace avd::dataset
