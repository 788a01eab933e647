// ZED/Kinect depth maps through avd::stereo::ReadDepthMap and SampleDepth. The first byte picks
// the file's extension, which the reader goes by (low 7 bits % 3: .png, .tiff, .pfm) and the PFM
// unit (bit 7: mm); the rest is the file.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "fuzz_support.h"
#include "libavd/stereo/depth_map.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  // OpenCV lets an image header ask for up to 2^30 pixels; that only measures the allocator.
  // 4 Mpx is more than any depth map (ZED 2K: 2.4 Mpx) and keeps the fuzzer on the parsers.
  setenv("OPENCV_IO_MAX_IMAGE_PIXELS", "4194304", 1);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  static const char* const kExtensions[] = {".png", ".tiff", ".pfm"};
  const std::string name = std::string("depth") + kExtensions[(data[0] & 0x7f) % 3];
  const auto path = avd::fuzz::WriteScratch(name, data + 1, size - 1);
  const double pfm_unit_m = data[0] & 0x80 ? 0.001 : 1.0;  // PFM in mm or m
  avd::fuzz::Guarded([&] {
    const cv::Mat depth = avd::stereo::ReadDepthMap(path, pfm_unit_m);
    avd::fuzz::Expect(depth.type() == CV_32F, "a depth map that is not CV_32F");
    // The centre, a corner, and a window hanging off the far edge, as anchors can.
    for (const auto& [u, v] : {std::pair{depth.cols / 2.0, depth.rows / 2.0}, std::pair{0.0, 0.0},
                               std::pair{depth.cols + 1.0, depth.rows - 0.5}}) {
      const avd::stereo::DepthSample s = avd::stereo::SampleDepth(depth, u, v);
      avd::fuzz::Expect(s.valid >= 0 && s.valid <= 25, "more valid pixels than a 5x5 window holds");
      avd::fuzz::Expect(s.valid == 0 || s.depth_m > 0, "a sampled depth that is not positive");
    }
  });
  return 0;
}
