#include "libavd/core/progress.h"

#include <unistd.h>

#include <algorithm>

namespace avd {

bool StderrIsTerminal() { return ::isatty(STDERR_FILENO) == 1; }

Progress::Progress(std::string label, int64_t total, bool enabled, std::FILE* out)
    : label_(std::move(label)),
      total_(std::max<int64_t>(total, 0)),
      enabled_(enabled),
      out_(out),
      start_(std::chrono::steady_clock::now()),
      last_draw_(start_ - std::chrono::seconds(1)) {}

Progress::~Progress() { Finish(); }

void Progress::Advance(int64_t n) { Set(done_ + n); }

void Progress::Set(int64_t done) {
  done_ = done;
  Draw(/*force=*/false);
}

void Progress::Finish() {
  if (finished_) return;
  finished_ = true;
  if (!enabled_) return;
  Draw(/*force=*/true);
  std::fputc('\n', out_);
  std::fflush(out_);
}

void Progress::Draw(bool force) {
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  // At most ten redraws a second: a terminal write per frame would cost more than the work.
  if (!force && now - last_draw_ < std::chrono::milliseconds(100)) return;
  last_draw_ = now;
  const double elapsed_s = std::chrono::duration<double>(now - start_).count();
  if (total_ > 0) {
    const double frac =
        std::clamp(static_cast<double>(done_) / static_cast<double>(total_), 0.0, 1.0);
    const double left_s = frac > 0.0 ? elapsed_s * (1.0 - frac) / frac : 0.0;
    std::fprintf(out_, "\r%s %3d%% (%lld/%lld) %5.1f s left ", label_.c_str(),
                 static_cast<int>(frac * 100.0), static_cast<long long>(done_),
                 static_cast<long long>(total_), left_s);
  } else {
    std::fprintf(out_, "\r%s %lld (%.1f s) ", label_.c_str(), static_cast<long long>(done_),
                 elapsed_s);
  }
  std::fflush(out_);
}

}  // namespace avd
