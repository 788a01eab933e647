// COCO uncompressed RLE, the "counts" list of pycocotools: column-major runs over an image,
// alternating background and object, the first run background (0 when the object starts at the
// first pixel). One encoder and one decoder for the suite (synth masks, dataset crops,
// predictions), kept free of any image type.
#pragma once

#include <cstdint>
#include <vector>

namespace avd {

// The runs of a height × width image whose pixel (y, x) is set when is_set(y, x); columns for
// which column_empty(x) holds are counted as background without looking at their pixels.
template <class IsSet, class ColumnEmpty>
std::vector<int64_t> RleEncode(int height, int width, IsSet is_set, ColumnEmpty column_empty) {
  std::vector<int64_t> counts;
  int64_t run = 0;
  bool current = false;
  for (int x = 0; x < width; ++x) {
    if (column_empty(x)) {
      if (current) {
        counts.push_back(run);
        run = 0;
        current = false;
      }
      run += height;
      continue;
    }
    for (int y = 0; y < height; ++y) {
      const bool v = is_set(y, x);
      if (v != current) {
        counts.push_back(run);
        run = 0;
        current = v;
      }
      ++run;
    }
  }
  counts.push_back(run);
  return counts;
}

template <class IsSet>
std::vector<int64_t> RleEncode(int height, int width, IsSet is_set) {
  return RleEncode(height, width, is_set, [](int) { return false; });
}

// Calls set(y, x) for every pixel the runs mark, up to the end of the height × width image
// (runs past it are cut off; a negative run, or an image of no pixels, marks nothing more: the
// callers' checks say why such input is wrong, this only never steps outside the image).
template <class Set>
void RleForEachSet(const std::vector<int64_t>& counts, int64_t height, int64_t width, Set set) {
  if (height <= 0 || width <= 0 || height > (int64_t{1} << 31) / 2 ||
      width > (int64_t{1} << 31) / 2)
    return;
  const int64_t total = height * width;
  int64_t pos = 0;
  bool value = false;
  for (const int64_t n : counts) {
    if (n < 0 || pos >= total) return;
    const int64_t end = n > total - pos ? total : pos + n;
    if (value) {
      for (int64_t k = pos; k < end; ++k)
        set(static_cast<int>(k % height), static_cast<int>(k / height));
    }
    pos = end;
    value = !value;
  }
}

}  // namespace avd
