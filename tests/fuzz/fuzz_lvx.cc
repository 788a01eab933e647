// The LVX reader (v1.0, v1.1, LVX2) on arbitrary bytes: every malformed file must be an
// avd::Error naming the byte offset, never a crash or an out-of-bounds read.
#include <cstddef>
#include <cstdint>

#include "fuzz_support.h"
#include "libavd/lidar/lvx.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto path = avd::fuzz::WriteScratch("scan.lvx", data, size);
  for (const bool keep_zero : {false, true}) {
    avd::fuzz::Guarded([&] {
      avd::lidar::LvxReadOptions options;
      options.keep_zero_points = keep_zero;
      const avd::lidar::LvxFile f = avd::lidar::ReadLvx(path, options);
      // What a read file promises: points come out of packages, at most 100 per package.
      avd::fuzz::Expect(f.points.size() <= static_cast<size_t>(f.packages) * 100,
                        "more points than packages hold");
      avd::fuzz::Expect(keep_zero || f.points.size() + static_cast<size_t>(f.zero_points) <=
                                         static_cast<size_t>(f.packages) * 100,
                        "zero points miscounted");
    });
  }
  return 0;
}
