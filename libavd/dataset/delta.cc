#include "libavd/dataset/delta.h"

#include <algorithm>
#include <cstdio>

#include "libavd/core/error.h"
#include "libavd/core/hash.h"
#include "libavd/dataset/h5.h"

namespace avd::dataset {
namespace {
constexpr const char* kComponent = "dataset.delta";

// The part of object `o`'s patch for sequence frame `frame` that lies inside `size`, as the
// patch's rectangle and where it lands; false when the object has no patch there.
bool PatchAt(const PastedObject& o, int frame, cv::Size size, cv::Rect* from, cv::Rect* to) {
  const int k = frame - o.frame0;
  if (k < 0 || k >= o.frames()) return false;
  const cv::Mat& p = o.rgba[static_cast<size_t>(k)];
  const cv::Rect placed(o.xy[static_cast<size_t>(k)], p.size());
  *to = placed & cv::Rect(cv::Point(0, 0), size);
  if (to->empty()) return false;
  *from = cv::Rect(to->tl() - placed.tl(), to->size());
  return true;
}

std::string Index3(size_t k) {
  char name[24];
  std::snprintf(name, sizeof(name), "%03zu", k);
  return name;
}
}  // namespace

void ComposeFrame(const Delta& d, int frame, cv::Mat* rgb) {
  for (const PastedObject& o : d.objects) {
    cv::Rect from, to;
    if (!PatchAt(o, frame, rgb->size(), &from, &to)) continue;
    const cv::Mat& p = o.rgba[static_cast<size_t>(frame - o.frame0)];
    for (int y = 0; y < to.height; ++y) {
      const uint8_t* src = p.ptr<uint8_t>(from.y + y, from.x);
      uint8_t* dst = rgb->ptr<uint8_t>(to.y + y, to.x);
      for (int x = 0; x < to.width; ++x, src += 4, dst += 3) {
        const unsigned a = src[3];
        if (a == 0) continue;
        for (int c = 0; c < 3; ++c)
          dst[c] = static_cast<uint8_t>((dst[c] * (255u - a) + src[c] * a + 127u) / 255u);
      }
    }
  }
}

void ComposeMask(const Delta& d, int frame, cv::Mat* mask) {
  for (const PastedObject& o : d.objects) {
    cv::Rect from, to;
    if (!PatchAt(o, frame, mask->size(), &from, &to)) continue;
    const cv::Mat& p = o.rgba[static_cast<size_t>(frame - o.frame0)];
    for (int y = 0; y < to.height; ++y) {
      const uint8_t* src = p.ptr<uint8_t>(from.y + y, from.x);
      uint8_t* dst = mask->ptr<uint8_t>(to.y + y, to.x);
      for (int x = 0; x < to.width; ++x, src += 4) {
        if (src[3] >= 128) dst[x] = static_cast<uint8_t>(o.label);
      }
    }
  }
}

void ComposeAudio(const Delta& d, std::vector<float>* audio) {
  const int64_t n = static_cast<int64_t>(audio->size());
  for (const PastedSound& s : d.sounds) {
    const float g = static_cast<float>(s.gain);
    const int64_t end = std::min<int64_t>(n, s.offset + static_cast<int64_t>(s.samples.size()));
    for (int64_t i = std::max<int64_t>(0, s.offset); i < end; ++i) {
      (*audio)[static_cast<size_t>(i)] += g * s.samples[static_cast<size_t>(i - s.offset)];
    }
  }
  if (d.audio_scale != 1.0) {
    const float k = static_cast<float>(d.audio_scale);
    for (float& v : *audio) v *= k;
  }
}

void ComposeAll(const Delta& d, std::vector<cv::Mat>* frames_rgb, std::vector<cv::Mat>* masks,
                std::vector<float>* audio) {
  for (size_t i = 0; i < frames_rgb->size(); ++i)
    ComposeFrame(d, static_cast<int>(i), &(*frames_rgb)[i]);
  for (size_t i = 0; i < masks->size(); ++i) ComposeMask(d, static_cast<int>(i), &(*masks)[i]);
  ComposeAudio(d, audio);
}

namespace {
// A patch at the same place as the one before it is stored as its difference from that one
// (per byte, modulo 256): an object at rest changes little from frame to frame, and its
// differences deflate to about half of its pixels (docs/augment.md, "Layout").
constexpr const char* kPreviousFrame = "previous-frame";

// out[i] += sign · prev[i], modulo 256, over prev's bytes.
void WrapAdd(const cv::Mat& prev, uint8_t* out, int sign) {
  const size_t n = prev.total() * prev.elemSize();
  const uint8_t* p = prev.data;
  for (size_t i = 0; i < n; ++i)
    out[i] = static_cast<uint8_t>(out[i] + (sign > 0 ? p[i] : 256 - p[i]));
}
}  // namespace

void WriteDelta(hid_t group, const Delta& d, int level) {
  h5::SetAttr(group, "audio_scale", d.audio_scale);
  h5::Handle objects = h5::CreateGroup(group, "objects");
  for (size_t k = 0; k < d.objects.size(); ++k) {
    const PastedObject& o = d.objects[k];
    h5::Handle g = h5::CreateGroup(objects.get(), Index3(k));
    for (const auto& [key, v] : o.attrs.items()) h5::SetJsonAttr(g.get(), key, v);
    h5::SetAttr(g.get(), "label", static_cast<int64_t>(o.label));
    h5::SetAttr(g.get(), "frame0", static_cast<int64_t>(o.frame0));
    const hsize_t f = o.rgba.size();
    const hsize_t h = f ? static_cast<hsize_t>(o.rgba[0].rows) : 1;
    const hsize_t w = f ? static_cast<hsize_t>(o.rgba[0].cols) : 1;
    // Colour and alpha apart: a hard alpha is 0/255 runs and deflates to almost nothing, and
    // the colour's zeros outside the mask run longer without the alpha between them.
    h5::Handle rgb =
        h5::CreateChunked(g.get(), "rgb", H5T_NATIVE_UINT8, {f, h, w, 3}, {1, h, w, 3}, level);
    h5::Handle alpha =
        h5::CreateChunked(g.get(), "alpha", H5T_NATIVE_UINT8, {f, h, w}, {1, h, w}, level);
    h5::SetAttr(g.get(), "rgb_coding", std::string(kPreviousFrame));
    std::vector<int32_t> xy;
    cv::Mat c3(static_cast<int>(h), static_cast<int>(w), CV_8UC3);
    cv::Mat c1(static_cast<int>(h), static_cast<int>(w), CV_8UC1);
    cv::Mat prev3;
    for (hsize_t i = 0; i < f; ++i) {
      const cv::Mat& p = o.rgba[i];
      if (p.type() != CV_8UC4 || p.rows != static_cast<int>(h) || p.cols != static_cast<int>(w)) {
        throw Error(kComponent, StrCat("object ", k, ": patch ", i, " is not a ", w, "x", h,
                                       " RGBA image like the first"));
      }
      cv::Mat out[] = {c3, c1};
      const int from_to[] = {0, 0, 1, 1, 2, 2, 3, 3};
      cv::mixChannels(&p, 1, out, 2, from_to, 4);
      const bool same_place = i > 0 && o.xy[i] == o.xy[i - 1];
      if (same_place) {
        cv::Mat d3 = c3.clone();
        WrapAdd(prev3, d3.data, -1);  // stored: this frame less the one before (mod 256)
        h5::WriteChunk(rgb.get(), {i, 0, 0, 0}, d3.data, d3.total() * 3, level);
      } else {
        h5::WriteChunk(rgb.get(), {i, 0, 0, 0}, c3.data, c3.total() * 3, level);
      }
      c3.copyTo(prev3);
      h5::WriteChunk(alpha.get(), {i, 0, 0}, c1.data, c1.total(), level);
      xy.push_back(o.xy[i].x);
      xy.push_back(o.xy[i].y);
    }
    h5::WriteSmall(g.get(), "xy", H5T_NATIVE_INT32, {f, 2}, xy.data());
  }
  h5::Handle sounds = h5::CreateGroup(group, "sounds");
  for (size_t k = 0; k < d.sounds.size(); ++k) {
    const PastedSound& s = d.sounds[k];
    h5::Handle g = h5::CreateGroup(sounds.get(), Index3(k));
    for (const auto& [key, v] : s.attrs.items()) h5::SetJsonAttr(g.get(), key, v);
    h5::SetAttr(g.get(), "offset", static_cast<int64_t>(s.offset));
    h5::SetAttr(g.get(), "gain", s.gain);
    h5::WriteFloats(g.get(), "samples", s.samples, level);
  }
}

namespace {
PastedObject ReadObject(hid_t g, const std::string& where) {
  PastedObject o;
  o.label = static_cast<int>(h5::GetAttrInt(g, "label"));
  o.frame0 = static_cast<int>(h5::GetAttrInt(g, "frame0"));
  if (o.label < 2 || o.label > 255)
    throw Error(kComponent, StrCat(where, ": label ", o.label, " is not in 2..255"));
  h5::Handle rgb = h5::OpenDataset(g, "rgb"), alpha = h5::OpenDataset(g, "alpha");
  const auto d = h5::Dims(rgb.get()), da = h5::Dims(alpha.get());
  if (d.size() != 4 || d[3] != 3 || d[1] == 0 || d[2] == 0 || d[1] > 16384 || d[2] > 16384)
    throw Error(kComponent, StrCat(where, ": rgb is not [F, h, w, 3] of 1 to 16384 a side"));
  if (da.size() != 3 || da[0] != d[0] || da[1] != d[1] || da[2] != d[2])
    throw Error(kComponent, StrCat(where, ": alpha is not [F, h, w] like rgb"));
  h5::Handle xyd = h5::OpenDataset(g, "xy");
  const auto dx = h5::Dims(xyd.get());
  if (dx.size() != 2 || dx[0] != d[0] || dx[1] != 2)
    throw Error(kComponent, StrCat(where, ": xy is not [", d[0], ", 2] like rgb"));
  std::vector<int32_t> xy(d[0] * 2);
  if (!xy.empty()) h5::ReadAll(xyd.get(), H5T_NATIVE_INT32, xy.data());
  const int h = static_cast<int>(d[1]), w = static_cast<int>(d[2]);
  const bool coded = h5::HasAttr(g, "rgb_coding");
  if (coded && h5::GetAttrString(g, "rgb_coding") != kPreviousFrame) {
    throw Error(kComponent, StrCat(where, ": rgb_coding '", h5::GetAttrString(g, "rgb_coding"),
                                   "' is not one this reader knows (", kPreviousFrame, ")"));
  }
  cv::Mat c3(h, w, CV_8UC3), c1(h, w, CV_8UC1), prev3;
  for (hsize_t i = 0; i < d[0]; ++i) {
    h5::ReadFrame(rgb.get(), i, c3.total() * 3, c3.data, where + ": rgb");
    if (coded && i > 0 && xy[2 * i] == xy[2 * i - 2] && xy[2 * i + 1] == xy[2 * i - 1])
      WrapAdd(prev3, c3.data, 1);
    c3.copyTo(prev3);
    h5::ReadFrame(alpha.get(), i, c1.total(), c1.data, where + ": alpha");
    cv::Mat p(h, w, CV_8UC4);
    const cv::Mat in[] = {c3, c1};
    const int from_to[] = {0, 0, 1, 1, 2, 2, 3, 3};
    cv::mixChannels(in, 2, &p, 1, from_to, 4);
    o.rgba.push_back(p);
    o.xy.emplace_back(xy[2 * i], xy[2 * i + 1]);
  }
  return o;
}

PastedSound ReadSound(hid_t g, const std::string& where) {
  PastedSound s;
  s.offset = h5::GetAttrInt(g, "offset");
  s.gain = h5::GetAttrDouble(g, "gain");
  if (s.offset < 0) throw Error(kComponent, StrCat(where, ": offset ", s.offset, " is negative"));
  h5::Handle smp = h5::OpenDataset(g, "samples");
  const auto d = h5::Dims(smp.get());
  if (d.size() != 1) throw Error(kComponent, StrCat(where, ": samples is not one-dimensional"));
  s.samples.resize(d[0]);
  if (!s.samples.empty()) h5::ReadAll(smp.get(), H5T_NATIVE_FLOAT, s.samples.data());
  return s;
}

// The names of a group's members, sorted (the 3-digit names sort in the composite order).
std::vector<std::string> Members(hid_t g) {
  std::vector<std::string> out;
  H5G_info_t info;
  if (H5Gget_info(g, &info) < 0) return out;
  for (hsize_t i = 0; i < info.nlinks; ++i) {
    char name[256] = {};
    H5Lget_name_by_idx(g, ".", H5_INDEX_NAME, H5_ITER_INC, i, name, sizeof(name), H5P_DEFAULT);
    out.emplace_back(name);
  }
  return out;
}
}  // namespace

Delta ReadDelta(hid_t group, const std::string& where) {
  Delta d;
  d.audio_scale = h5::HasAttr(group, "audio_scale") ? h5::GetAttrDouble(group, "audio_scale") : 1;
  if (!(d.audio_scale > 0 && d.audio_scale <= 1))
    throw Error(kComponent, StrCat(where, ": audio_scale ", d.audio_scale, " is not in (0, 1]"));
  if (h5::Exists(group, "objects")) {
    h5::Handle objects = h5::OpenGroup(group, "objects");
    for (const std::string& k : Members(objects.get())) {
      h5::Handle g = h5::OpenGroup(objects.get(), k);
      d.objects.push_back(ReadObject(g.get(), StrCat(where, ": objects/", k)));
    }
  }
  if (h5::Exists(group, "sounds")) {
    h5::Handle sounds = h5::OpenGroup(group, "sounds");
    for (const std::string& k : Members(sounds.get())) {
      h5::Handle g = h5::OpenGroup(sounds.get(), k);
      d.sounds.push_back(ReadSound(g.get(), StrCat(where, ": sounds/", k)));
    }
  }
  return d;
}

std::string SequenceContentSha256(hid_t group, const std::string& where) {
  h5::SilenceErrors();
  Sha256 sha;
  std::vector<uint8_t> buf;
  for (const char* name : {"video_pts", "audio", "video", "masks"}) {
    if (!h5::Exists(group, name)) continue;
    h5::Handle ds = h5::OpenDataset(group, name);
    const auto dims = h5::Dims(ds.get());
    sha.Update(name, std::char_traits<char>::length(name));
    sha.Update(dims.data(), dims.size() * sizeof(hsize_t));
    const h5::Handle dcpl(H5Dget_create_plist(ds.get()));
    if (H5Pget_layout(dcpl.get()) != H5D_CHUNKED) {
      const h5::Handle type(H5Dget_type(ds.get()));
      buf.resize(static_cast<size_t>(H5Dget_storage_size(ds.get())));
      if (!buf.empty()) h5::ReadAll(ds.get(), type.get(), buf.data());
      sha.Update(buf.data(), buf.size());
      continue;
    }
    hsize_t chunks = 0;
    const h5::Handle space(H5Dget_space(ds.get()));
    if (H5Dget_num_chunks(ds.get(), space.get(), &chunks) < 0)
      throw Error(kComponent, StrCat(where, ": ", name, ": cannot list its chunks"));
    std::vector<hsize_t> offset(dims.size());
    for (hsize_t c = 0; c < chunks; ++c) {
      unsigned filters = 0;
      haddr_t addr = 0;
      hsize_t size = 0;
      if (H5Dget_chunk_info(ds.get(), space.get(), c, offset.data(), &filters, &addr, &size) < 0)
        throw Error(kComponent, StrCat(where, ": ", name, ": cannot read chunk ", c));
      buf.resize(size);
      uint32_t mask = 0;
      if (H5Dread_chunk(ds.get(), H5P_DEFAULT, offset.data(), &mask, buf.data()) < 0)
        throw Error(kComponent, StrCat(where, ": ", name, ": cannot read chunk ", c));
      sha.Update(offset.data(), offset.size() * sizeof(hsize_t));
      sha.Update(buf.data(), buf.size());
    }
  }
  return sha.HexDigest();
}

}  // namespace avd::dataset
