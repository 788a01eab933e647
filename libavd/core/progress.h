// Progress for long work on a terminal: "label  42% (120/286)  3 s left". Silent when stderr is
// not a terminal, so logs and CI output stay clean.
#pragma once

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <string>

namespace avd {

// True when stderr is a terminal.
bool StderrIsTerminal();

class Progress {
 public:
  // `total` may be 0 when unknown (then only the count is shown). `out` is stderr unless a test
  // passes its own stream; `enabled` defaults to "stderr is a terminal".
  Progress(std::string label, int64_t total, bool enabled = StderrIsTerminal(),
           std::FILE* out = stderr);
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  void Advance(int64_t n = 1);
  void Set(int64_t done);
  // Draws the final line and a newline; later calls do nothing.
  void Finish();

  int64_t done() const { return done_; }

 private:
  void Draw(bool force);

  std::string label_;
  int64_t total_;
  int64_t done_ = 0;
  bool enabled_;
  bool finished_ = false;
  std::FILE* out_;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_draw_;
};

}  // namespace avd
