// Safe path handling: manifest paths that stay inside their session, and outputs that are
// written to a temporary name and renamed, so an interrupted run leaves the old file intact.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>

namespace avd {

// True when `path` equals `root` or lies below it (both absolute and normalised).
bool PathWithin(const std::filesystem::path& root, const std::filesystem::path& path);

// Resolves `relative` (as written in a manifest) inside `root` and returns the absolute,
// normalised path. Rejects an empty or absolute path, one that climbs out of `root` through
// "..", and one whose existing part is a symlink leading outside `root`. `what` names the
// field in the message ("clips/3/path").
std::filesystem::path ResolveInside(const std::filesystem::path& root, std::string_view relative,
                                    std::string_view what);

// An output file written under a temporary name next to its final path and renamed over it by
// Commit(). Destroyed without Commit(), it removes the temporary file: the previous result stays.
class AtomicFile {
 public:
  explicit AtomicFile(std::filesystem::path final_path);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  // Where to write now.
  const std::filesystem::path& temp_path() const { return temp_path_; }
  const std::filesystem::path& final_path() const { return final_path_; }
  // Renames the temporary file to the final path (atomic on one filesystem).
  void Commit();

 private:
  std::filesystem::path final_path_;
  std::filesystem::path temp_path_;
  bool committed_ = false;
};

// Writes `content` to `path` through an AtomicFile.
void WriteFileAtomic(const std::filesystem::path& path, std::string_view content);

// Output folders are staged next to their final path as `<out>.partial-<pid>` and swapped in
// whole. StagingPath names the stage of this process; RemoveStaleStages removes stages left by
// processes that no longer run (killed builds); SwapDirectoryInto puts `staged` in place of
// `out` in one step (renameat2 RENAME_EXCHANGE), so an interrupted run leaves the old folder
// whole, then removes the old one.
std::filesystem::path StagingPath(const std::filesystem::path& out);
void RemoveStaleStages(const std::filesystem::path& out);
// Removes the AtomicFile temporaries (`<name>.tmp-<pid>-<n>`) in `dir` whose process no longer
// runs; those of a live writer (another build sharing a --cache) are left alone.
void RemoveStaleTemps(const std::filesystem::path& dir);
void SwapDirectoryInto(const std::filesystem::path& staged, const std::filesystem::path& out);

// Refuses what is not a regular file before anything reads it, naming it: a missing path, a
// folder (which would read as an empty file), a FIFO or a device (which would block or never end).
void CheckRegularFile(const std::filesystem::path& path, std::string_view component);

// Reads a whole regular file (CheckRegularFile first); the error names the file.
std::string ReadFile(const std::filesystem::path& path);

// The file name's extension in lower case (".PCD" -> ".pcd"), what readers pick a format by.
std::string LowerExtension(const std::filesystem::path& path);

}  // namespace avd
