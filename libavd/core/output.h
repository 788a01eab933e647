// Where a tool writes, made safe. Every output folder or file of the suite (a dataset, a shard, a
// synthetic session, a report, a calibration) is prepared through an OutputTarget before any work
// starts, so that:
//   - the path is normalised first ("avd/", "./avd/." and "avd" are one path), and the folder the
//     user stands in (or one above it) is never a target: it cannot be replaced from inside;
//   - an output never equals, lies inside or holds one of the run's inputs (`avd-build --session s
//     --out s` would otherwise replace the recordings it reads);
//   - only a previous output of the same tool is ever replaced, recognised by its marker file (the
//     dataset card, shard.json, truth.json, report.json, calib.json); anything else that is there
//     (a user's folder with files, a regular file) is refused and left untouched;
//   - one writer at a time: `<out>.lock` beside the output is held (flock) for the whole run, and
//     a second writer is refused with the holder's pid.
// Refusals are avd::Error (exit 1) naming the path and what is there.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace avd {

// What a tool's previous output looks like.
struct OutputKind {
  std::string tool;  // "avd-build": named in messages, and matched against tool_pointer
  std::string what;  // "dataset", "shard", "session", "report", "calibration"
  // File inside the output folder whose JSON says what the folder is ("dataset.json"); empty
  // when the output is itself a JSON file.
  std::string marker;
  std::string format;        // the marker's "format" value ("avd-dataset")
  std::string tool_pointer;  // JSON pointer that must hold `tool` ("/tool/name"); empty: none
  bool IsFolder() const { return !marker.empty(); }
};

// The absolute, normalised form of an output path, without a trailing separator. Refuses an empty
// path, the root, and the current directory or any folder above it. `flag` names the option.
std::filesystem::path NormalizeOutputPath(const std::filesystem::path& out, std::string_view flag);

// Refuses `out` when it is, lies inside, or holds any of `inputs` (symlinks followed).
void CheckNoOverlap(const std::filesystem::path& out,
                    const std::vector<std::filesystem::path>& inputs, std::string_view flag);

// Whether `out` may be replaced by a new output of `kind`: nothing there, an empty folder (for a
// folder output), or a previous output of the same kind. Throws otherwise, touching nothing.
void CheckReplaceable(const std::filesystem::path& out, const OutputKind& kind,
                      std::string_view flag);

// An exclusive lock on an output: `<out>.lock` beside it, held with flock(2) until destroyed
// (the kernel drops it when a process dies, so a killed run never blocks the next). The file holds
// the pid; a second writer is refused with it. The file is removed on release.
class OutputLock {
 public:
  explicit OutputLock(const std::filesystem::path& out);
  ~OutputLock();
  OutputLock(const OutputLock&) = delete;
  OutputLock& operator=(const OutputLock&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
  int fd_ = -1;
};

// The steps above in order: normalise, refuse overlaps with the inputs, lock, refuse what is not
// a previous output of this kind. Hold it for the whole run.
class OutputTarget {
 public:
  OutputTarget(const std::filesystem::path& out, const OutputKind& kind,
               const std::vector<std::filesystem::path>& inputs, std::string_view flag = "--out");
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
  OutputLock lock_;
};

}  // namespace avd
