#include "libavd/core/paths.h"

#include <fcntl.h>
#include <linux/fs.h>
#include <signal.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <system_error>

#include "libavd/core/error.h"

namespace fs = std::filesystem;

namespace avd {
using fs_path = std::filesystem::path;
namespace {
constexpr const char* kComponent = "core.paths";

}  // namespace

bool PathWithin(const fs::path& root, const fs::path& path) {
  auto r = root.begin();
  auto p = path.begin();
  for (; r != root.end(); ++r, ++p) {
    if (r->empty()) continue;  // trailing separator of root
    if (p == path.end() || *r != *p) return false;
  }
  return true;
}

fs::path ResolveInside(const fs::path& root, std::string_view relative, std::string_view what) {
  const std::string rel(relative);
  if (rel.empty()) throw Error(kComponent, StrCat(what, ": empty path"));
  const fs::path rel_path(rel);
  if (rel_path.is_absolute()) {
    throw Error(kComponent,
                StrCat(what, ": '", rel, "' is absolute; paths are relative to ", root.string()));
  }
  std::error_code ec;
  const fs::path root_abs = fs::weakly_canonical(fs::absolute(root), ec);
  if (ec)
    throw Error(kComponent, StrCat(what, ": cannot resolve ", root.string(), ": ", ec.message()));
  fs::path lexical = (root_abs / rel_path).lexically_normal();
  if (!PathWithin(root_abs, lexical)) {
    throw Error(kComponent, StrCat(what, ": '", rel, "' escapes ", root_abs.string()));
  }
  // Follow symlinks of the part that exists: a link may not lead outside either.
  const fs::path real = fs::weakly_canonical(lexical, ec);
  if (ec) throw Error(kComponent, StrCat(what, ": cannot resolve '", rel, "': ", ec.message()));
  if (!PathWithin(root_abs, real)) {
    throw Error(kComponent, StrCat(what, ": '", rel, "' leads outside ", root_abs.string(),
                                   " (through a symlink to ", real.string(), ")"));
  }
  return lexical;
}

AtomicFile::AtomicFile(fs::path final_path) : final_path_(std::move(final_path)) {
  static std::atomic<unsigned> counter{0};
  temp_path_ = final_path_;
  temp_path_ += StrCat(".tmp-", ::getpid(), "-", counter++);
}

AtomicFile::~AtomicFile() {
  if (!committed_) {
    std::error_code ec;
    fs::remove(temp_path_, ec);
  }
}

void AtomicFile::Commit() {
  std::error_code ec;
  fs::rename(temp_path_, final_path_, ec);
  if (ec) {
    throw Error(kComponent, StrCat("cannot rename ", temp_path_.string(), " to ",
                                   final_path_.string(), ": ", ec.message()));
  }
  committed_ = true;
}

void WriteFileAtomic(const fs::path& path, std::string_view content) {
  AtomicFile file(path);
  {
    std::ofstream out(file.temp_path(), std::ios::binary);
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
    out.close();
    if (!out) throw Error(kComponent, StrCat("cannot write ", file.temp_path().string()));
  }
  file.Commit();
}

void CheckRegularFile(const fs::path& path, std::string_view component) {
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  const std::string c(component);
  if (!fs::exists(st)) throw Error(c, StrCat(path.string(), ": no such file"));
  if (fs::is_directory(st)) throw Error(c, StrCat(path.string(), ": is a folder, not a file"));
  if (!fs::is_regular_file(st)) {
    throw Error(c, StrCat(path.string(), ": is not a regular file (",
                          fs::is_fifo(st)     ? "a FIFO"
                          : fs::is_socket(st) ? "a socket"
                                              : "a device",
                          "): only files on disk are read"));
  }
}

std::string ReadFile(const fs::path& path) {
  CheckRegularFile(path, kComponent);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(kComponent, StrCat(path.string(), ": cannot open for reading"));
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) throw Error(kComponent, StrCat(path.string(), ": read error"));
  return buffer.str();
}

fs_path StagingPath(const fs_path& out) {
  fs_path stage = out;
  stage += StrCat(".partial-", ::getpid());
  return stage;
}

namespace {
// True when `digits` (up to `end`, or a '-' with `dash_ok`) names a pid that no longer runs.
bool DeadPid(const char* digits, bool dash_ok) {
  char* end = nullptr;
  const long pid = std::strtol(digits, &end, 10);
  if (end == digits || !(*end == '\0' || (dash_ok && *end == '-'))) return false;
  return pid > 0 && ::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH;
}
}  // namespace

void RemoveStaleStages(const fs_path& out) {
  std::error_code ec;
  const fs_path parent = out.has_parent_path() ? out.parent_path() : fs_path(".");
  if (!std::filesystem::is_directory(parent, ec)) return;
  const std::string prefix = out.filename().string() + ".partial-";
  for (const auto& e : std::filesystem::directory_iterator(parent, ec)) {
    const std::string n = e.path().filename().string();
    if (n.rfind(prefix, 0) == 0 && DeadPid(n.c_str() + prefix.size(), false))
      std::filesystem::remove_all(e.path(), ec);
  }
}

void RemoveStaleTemps(const fs_path& dir) {
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec)) {
    const std::string n = e.path().filename().string();
    const size_t at = n.rfind(".tmp-");
    if (at != std::string::npos && DeadPid(n.c_str() + at + 5, true))
      std::filesystem::remove(e.path(), ec);
  }
}

void SwapDirectoryInto(const fs_path& staged, const fs_path& out) {
  std::error_code ec;
  if (std::filesystem::exists(out, ec)) {
    if (::syscall(SYS_renameat2, AT_FDCWD, staged.c_str(), AT_FDCWD, out.c_str(),
                  RENAME_EXCHANGE) != 0) {
      throw Error("core.paths", StrCat("cannot swap ", staged.string(), " into ", out.string(),
                                       ": ", std::strerror(errno)));
    }
    std::filesystem::remove_all(staged, ec);  // now the old folder
  } else {
    if (out.has_parent_path()) std::filesystem::create_directories(out.parent_path());
    std::filesystem::rename(staged, out);
  }
}

std::string LowerExtension(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

}  // namespace avd
