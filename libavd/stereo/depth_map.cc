#include "libavd/stereo/depth_map.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <vector>

#include "libavd/core/error.h"
#include "libavd/core/paths.h"
#include "libavd/core/stats.h"

namespace avd::stereo {
namespace {
constexpr const char* kComponent = "stereo.depth";

cv::Mat ReadPfm(const std::filesystem::path& path, double unit_m) {
  const std::string bytes = ReadFile(path);
  std::istringstream in(bytes);
  std::string magic;
  int w = 0, h = 0;
  double scale = 0;
  in >> magic >> w >> h >> scale;
  if ((magic != "Pf" && magic != "PF") || w <= 0 || h <= 0 || scale == 0 || !in) {
    throw Error(kComponent, StrCat(path.string(), ": not a PFM file (bad header at byte 0)"));
  }
  in.get();  // the single whitespace after the scale
  const std::streamoff at = in.tellg();
  if (!in || at < 0)
    throw Error(kComponent,
                StrCat(path.string(), ": truncated PFM: the header ends at the end of the file"));
  const auto offset = static_cast<size_t>(at);
  const int channels = magic == "PF" ? 3 : 1;
  const size_t need = static_cast<size_t>(w) * h * channels * 4;
  if (bytes.size() < offset + need) {
    throw Error(kComponent,
                StrCat(path.string(), ": truncated PFM: ", need, " bytes of data expected at byte ",
                       offset, ", ", bytes.size() - offset, " there"));
  }
  const bool little = scale < 0;
  cv::Mat out(h, w, CV_32F);
  for (int y = 0; y < h; ++y) {
    // PFM stores rows bottom to top.
    const char* row = bytes.data() + offset + static_cast<size_t>(h - 1 - y) * w * channels * 4;
    for (int x = 0; x < w; ++x) {
      uint32_t u;
      std::memcpy(&u, row + static_cast<size_t>(x) * channels * 4, 4);
      if (!little) u = __builtin_bswap32(u);
      float f;
      std::memcpy(&f, &u, 4);
      out.at<float>(y, x) = std::isfinite(f) && f > 0 ? static_cast<float>(f * unit_m)
                                                      : std::numeric_limits<float>::quiet_NaN();
    }
  }
  return out;
}
}  // namespace

cv::Mat ReadDepthMap(const std::filesystem::path& path, double pfm_unit_m) {
  CheckRegularFile(path, kComponent);  // a FIFO would block imread
  const std::string ext = LowerExtension(path);
  if (ext == ".pfm") return ReadPfm(path, pfm_unit_m);
  cv::Mat raw;
  try {
    raw = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    // OpenCV picks the decoder by content and some throw on bad headers.
    throw Error(kComponent, StrCat(path.string(), ": cannot decode as an image (", e.err, ")"));
  }
  if (raw.empty()) throw Error(kComponent, StrCat(path.string(), ": cannot decode as an image"));
  if (raw.channels() != 1 || (raw.depth() != CV_16U && raw.depth() != CV_32F)) {
    throw Error(kComponent,
                StrCat(path.string(),
                       ": a depth map must be one 16-bit channel in mm (or float); this one has ",
                       raw.channels(), " channel(s) of depth ", raw.depth()));
  }
  cv::Mat out(raw.rows, raw.cols, CV_32F);
  for (int y = 0; y < raw.rows; ++y) {
    for (int x = 0; x < raw.cols; ++x) {
      const double v =
          raw.depth() == CV_16U ? raw.at<uint16_t>(y, x) / 1000.0 : raw.at<float>(y, x) / 1000.0;
      out.at<float>(y, x) = v > 0 && std::isfinite(v) ? static_cast<float>(v)
                                                      : std::numeric_limits<float>::quiet_NaN();
    }
  }
  return out;
}

void WriteDepthPng16(const std::filesystem::path& path, const cv::Mat& depth_m) {
  CV_Assert(depth_m.type() == CV_32F);
  cv::Mat mm(depth_m.rows, depth_m.cols, CV_16U);
  for (int y = 0; y < depth_m.rows; ++y) {
    for (int x = 0; x < depth_m.cols; ++x) {
      const float d = depth_m.at<float>(y, x);
      mm.at<uint16_t>(y, x) = std::isfinite(d) && d > 0
                                  ? static_cast<uint16_t>(std::min(65535L, std::lround(d * 1000.0)))
                                  : 0;
    }
  }
  std::vector<uchar> buf;
  if (!cv::imencode(".png", mm, buf))
    throw Error(kComponent, StrCat(path.string(), ": PNG encoding failed"));
  WriteFileAtomic(path, std::string_view(reinterpret_cast<const char*>(buf.data()), buf.size()));
}

void WriteDepthPfm(const std::filesystem::path& path, const cv::Mat& depth_m) {
  CV_Assert(depth_m.type() == CV_32F);
  std::string out = StrCat("Pf\n", depth_m.cols, " ", depth_m.rows, "\n-1.0\n");
  for (int y = depth_m.rows - 1; y >= 0; --y) {
    out.append(reinterpret_cast<const char*>(depth_m.ptr<float>(y)),
               static_cast<size_t>(depth_m.cols) * 4);
  }
  WriteFileAtomic(path, out);
}

DepthSample SampleDepth(const cv::Mat& depth_m, double u, double v, int radius_px) {
  DepthSample s;
  s.depth_m = std::numeric_limits<double>::quiet_NaN();
  const int cx = static_cast<int>(std::lround(u));
  const int cy = static_cast<int>(std::lround(v));
  std::vector<double> vals;
  for (int y = cy - radius_px; y <= cy + radius_px; ++y) {
    for (int x = cx - radius_px; x <= cx + radius_px; ++x) {
      if (x < 0 || y < 0 || x >= depth_m.cols || y >= depth_m.rows) continue;
      const float d = depth_m.at<float>(y, x);
      if (std::isfinite(d) && d > 0) vals.push_back(d);
    }
  }
  s.valid = static_cast<int>(vals.size());
  if (vals.empty()) return s;
  s.depth_m = Median(vals);
  std::vector<double> dev;
  dev.reserve(vals.size());
  for (double d : vals) dev.push_back(std::abs(d - s.depth_m));
  s.spread_m = Median(dev);
  return s;
}

}  // namespace avd::stereo
