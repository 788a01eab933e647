// predictions.jsonl (any model's output, so untrusted) through avd::eval::ReadPredictions:
// schema check per line, then boxes and COCO RLE masks.
#include <cstddef>
#include <cstdint>

#include "fuzz_support.h"
#include "libavd/eval/predictions.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto path = avd::fuzz::WriteScratch("predictions.jsonl", data, size);
  avd::fuzz::Guarded([&] {
    for (const avd::eval::Prediction& p : avd::eval::ReadPredictions(path)) {
      avd::fuzz::Expect(p.line >= 1, "prediction without its line number");
      // Written back the way avd-eval does: a mask read must encode again.
      (void)p.ToJson();
    }
  });
  return 0;
}
