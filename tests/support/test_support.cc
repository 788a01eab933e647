#include "support/test_support.h"

#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>

namespace fs = std::filesystem;

namespace avd::test {

TempDir::TempDir() {
  static std::atomic<int> counter{0};
  path_ = fs::temp_directory_path() /
          ("avd-test-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
  fs::remove_all(path_);
  fs::create_directories(path_);
}

TempDir::~TempDir() {
  std::error_code ec;
  fs::remove_all(path_, ec);
}

fs::path DataPath(const std::string& name) { return fs::path(AVD_TEST_DATA_DIR) / name; }
std::string Num(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

std::filesystem::path FixturePath(const std::string& name) {
  const char* dir = std::getenv("AVD_FIXTURES");
  return dir ? std::filesystem::path(dir) / name : std::filesystem::path();
}

fs::path ToolPath(const std::string& tool) { return fs::path(AVD_BIN_DIR) / tool; }

std::string Quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'')
      out += "'\\''";
    else
      out += c;
  }
  return out + "'";
}

CommandResult RunCommand(const std::string& command_line) {
  TempDir tmp;
  const fs::path out = tmp / "stdout";
  const fs::path err = tmp / "stderr";
  const std::string cmd = command_line + " >" + Quote(out.string()) + " 2>" + Quote(err.string());
  const int status = std::system(cmd.c_str());
  CommandResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  auto slurp = [](const fs::path& p) {
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  };
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

cv::Mat PatternFrame(int width, int height, int64_t index, int64_t flash_index) {
  cv::Mat m(height, width, CV_8UC3);
  if (index == flash_index) {
    m.setTo(cv::Scalar(255, 255, 255));
    return m;
  }
  for (int y = 0; y < height; ++y) {
    auto* row = m.ptr<cv::Vec3b>(y);
    for (int x = 0; x < width; ++x) {
      const int v =
          (x * 3 + y * 2 + static_cast<int>(index) * 5) & 0x7f;  // a drifting ramp, never bright
      row[x] = cv::Vec3b(static_cast<uint8_t>(v), static_cast<uint8_t>(64 + v / 2),
                         static_cast<uint8_t>(((x / 16 + y / 16 + index) & 1) ? 100 : 30));
    }
  }
  return m;
}

std::vector<float> ClickTrack(int rate_hz, int64_t samples, double t0_s, double t_click_s,
                              float amplitude) {
  std::vector<float> out(static_cast<size_t>(samples), 0.0f);
  constexpr double kSigma = 0.4e-3;
  constexpr double kFreq = 2000.0;
  for (int64_t i = 0; i < samples; ++i) {
    const double t = t0_s + static_cast<double>(i) / rate_hz - t_click_s;
    if (std::abs(t) > 8 * kSigma) continue;
    out[static_cast<size_t>(i)] = static_cast<float>(
        amplitude * std::exp(-0.5 * t * t / (kSigma * kSigma)) * std::cos(2 * M_PI * kFreq * t));
  }
  return out;
}

double BestLag(const std::vector<float>& signal, const std::vector<float>& reference, int max_lag) {
  auto corr = [&](int lag) {
    double s = 0.0;
    for (size_t i = 0; i < reference.size(); ++i) {
      const int64_t j = static_cast<int64_t>(i) + lag;
      if (j < 0 || j >= static_cast<int64_t>(signal.size())) continue;
      s += static_cast<double>(reference[i]) * signal[static_cast<size_t>(j)];
    }
    return s;
  };
  int best = -max_lag;
  double best_v = corr(best);
  for (int lag = -max_lag + 1; lag <= max_lag; ++lag) {
    const double v = corr(lag);
    if (v > best_v) {
      best_v = v;
      best = lag;
    }
  }
  const double l = corr(best - 1);
  const double r = corr(best + 1);
  const double denom = l - 2 * best_v + r;
  return best + (std::abs(denom) > 1e-12 ? 0.5 * (l - r) / denom : 0.0);
}

}  // namespace avd::test
