// A truth masks file (truth/<clip>_masks.json, "avd-masks", written by avd-synth) through the
// reader avd-build uses, avd::dataset::LoadMasks (schemas/masks.schema.json, every mask's runs
// covering its size), then every frame's mask decoded with avd::RleForEachSet as build.cc's
// DecodeRleCrop does: each pixel it hands out must lie in the image.
#include <cstddef>
#include <cstdint>

#include "fuzz_support.h"
#include "libavd/core/rle.h"
#include "libavd/dataset/manifest.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto path = avd::fuzz::WriteScratch("clip_masks.json", data, size);
  avd::fuzz::Guarded([&] {
    const nlohmann::json masks = avd::dataset::LoadMasks(path);
    for (const nlohmann::json& f : masks["frames"]) {
      if (!f.contains("rle")) continue;
      const int64_t h = f["rle"]["size"][0], w = f["rle"]["size"][1];
      int64_t set_pixels = 0;
      avd::RleForEachSet(f["rle"]["counts"].get<std::vector<int64_t>>(), h, w, [&](int y, int x) {
        avd::fuzz::Expect(y >= 0 && y < h && x >= 0 && x < w,
                          "RleForEachSet: a pixel outside the image");
        ++set_pixels;
      });
      avd::fuzz::Expect(set_pixels <= h * w, "RleForEachSet: more pixels than the image has");
    }
  });
  return 0;
}
