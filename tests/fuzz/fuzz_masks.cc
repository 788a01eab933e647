// A truth masks file (truth/<clip>_masks.json, "avd-masks", written by avd-synth) as the
// dataset build reads it: avd::json::Parse, then every frame's COCO RLE decoded with
// avd::RleForEachSet against the file's size, as libavd/dataset/build.cc (WriteEntry,
// DecodeRleCrop) does. ReadMasks below stands in for the masks reader the dataset module is
// getting (schemas/masks.schema.json); once it lands, LLVMFuzzerTestOneInput calls that instead
// (one line) and ReadMasks goes.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "fuzz_support.h"
#include "libavd/core/json.h"
#include "libavd/core/rle.h"

namespace {
constexpr const char* kComponent = "fuzz.masks";
using avd::json::Json;

[[noreturn]] void Bad(const std::string& why) {
  throw avd::Error(kComponent, "masks.json: " + why);
}

// The [height, width] at `j`, both in 1..4096 (a phone frame; build.cc compares with the clip's).
std::pair<int64_t, int64_t> Size(const Json& j, const std::string& where) {
  if (!j.is_array() || j.size() != 2 || !j[0].is_number_integer() || !j[1].is_number_integer()) {
    Bad(where + ": not [height, width]");
  }
  const int64_t h = j[0].get<int64_t>(), w = j[1].get<int64_t>();
  if (h < 1 || w < 1 || h > 4096 || w > 4096) Bad(where + ": size out of range");
  return {h, w};
}

// Decodes every frame's mask; returns the set pixels of all frames.
int64_t ReadMasks(std::string_view text) {
  const Json m = avd::json::Parse(text, "masks.json");
  if (!m.is_object() || m.value("format", Json()) != "avd-masks") Bad("format is not avd-masks");
  const std::pair<int64_t, int64_t> size = Size(m.value("size", Json()), "size");
  const int64_t h = size.first,
                w = size.second;  // not a structured binding: clang 14 cannot capture one
  if (!m.contains("frames") || !m["frames"].is_array()) Bad("frames: not an array");
  int64_t set_pixels = 0;
  for (size_t i = 0; i < m["frames"].size(); ++i) {
    const Json& f = m["frames"][i];
    const std::string where = "frames/" + std::to_string(i);
    if (!f.is_object()) Bad(where + ": not an object");
    if (!f.contains("rle")) continue;  // no object in view
    const Json& rle = f["rle"];
    if (!rle.is_object() || !rle.contains("counts") || !rle["counts"].is_array())
      Bad(where + "/rle: no counts");
    // build.cc decodes only masks of the clip's own size.
    if (Size(rle.value("size", Json()), where + "/rle/size") != size) continue;
    std::vector<int64_t> counts;
    for (const Json& c : rle["counts"]) {
      if (!c.is_number_integer()) Bad(where + "/rle/counts: not integers");
      counts.push_back(c.get<int64_t>());
    }
    // build.cc writes each pixel into a crop after its own bounds check; here every pixel must
    // lie in the image, as RleForEachSet promises.
    avd::RleForEachSet(counts, h, w, [&](int y, int x) {
      avd::fuzz::Expect(y >= 0 && y < h && x >= 0 && x < w,
                        "RleForEachSet: a pixel outside the image");
      ++set_pixels;
    });
    // What the masks reader adds: the runs cover the image exactly.
    int64_t sum = 0;
    for (const int64_t c : counts) {
      if (c < 0 || __builtin_add_overflow(sum, c, &sum))
        Bad(where + "/rle/counts: a negative or huge run");
    }
    if (sum != h * w) Bad(where + "/rle/counts: the runs do not cover the image");
  }
  return set_pixels;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  avd::fuzz::Guarded([&] { ReadMasks(text); });
  return 0;
}
