// Helpers shared by the tests: temporary folders, running the real binaries, and signals with
// known truth (a flash at a known frame, a click at a known, fractional sample time).
#pragma once

#include <cstdint>
#include <filesystem>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace avd::test {

// A fresh folder under the system temp dir, removed with the object.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

// tests/data/<name>
std::filesystem::path DataPath(const std::string& name);
// $AVD_FIXTURES/<name>: the session (session20) and dataset (dataset20) the CTest fixtures
// make once per run; empty when the variable is not set (a test binary run by hand).
std::filesystem::path FixturePath(const std::string& name);
// build/bin/<tool>
std::filesystem::path ToolPath(const std::string& tool);

struct CommandResult {
  int exit_code = -1;
  std::string out;  // stdout
  std::string err;  // stderr
};
// Runs a shell command line, capturing stdout and stderr separately.
CommandResult RunCommand(const std::string& command_line);
// A double with all its digits, for a command line.
std::string Num(double v);
// Single-quotes for the shell.
std::string Quote(const std::string& s);

// A textured frame that changes from frame to frame; all white at `flash_index`.
cv::Mat PatternFrame(int width, int height, int64_t index, int64_t flash_index);

// A 2 kHz tone burst under a Gaussian envelope (sigma 0.4 ms) centred at `t_click_s`, sampled
// at `rate_hz` from time `t0_s`: band-limited, so codecs keep its position.
std::vector<float> ClickTrack(int rate_hz, int64_t samples, double t0_s, double t_click_s,
                              float amplitude = 0.5f);

// Lag (in samples, sub-sample by parabolic interpolation) that best aligns `signal` with
// `reference` (positive: `signal` is late), searched in [-max_lag, max_lag].
double BestLag(const std::vector<float>& signal, const std::vector<float>& reference, int max_lag);

}  // namespace avd::test
