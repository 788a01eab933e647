#include "libavd/core/output.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <nlohmann/json.hpp>
#include <system_error>

#include "libavd/core/error.h"
#include "libavd/core/paths.h"

namespace fs = std::filesystem;

namespace avd {
namespace {
constexpr const char* kComponent = "core.output";

fs::path Real(const fs::path& p) {
  std::error_code ec;
  fs::path r = fs::weakly_canonical(fs::absolute(p), ec);
  return ec ? fs::absolute(p).lexically_normal() : r;
}

// "clips, lidar, session.json and 3 more": what a refusal shows of a folder.
std::string Contents(const fs::path& dir) {
  std::error_code ec;
  std::vector<std::string> names;
  size_t total = 0;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (names.size() < 4) names.push_back(e.path().filename().string());
    ++total;
  }
  std::string out;
  for (size_t k = 0; k < names.size(); ++k) out += (k ? ", " : "") + names[k];
  if (total > names.size()) out += StrCat(" and ", total - names.size(), " more");
  return out;
}

// Whether the JSON file at `marker` says it is an output of `kind`.
bool IsMarker(const fs::path& marker, const OutputKind& kind) {
  std::error_code ec;
  if (!fs::is_regular_file(marker, ec)) return false;
  try {
    const nlohmann::json j = nlohmann::json::parse(ReadFile(marker));
    if (!j.is_object() || j.value("format", std::string()) != kind.format) return false;
    if (kind.tool_pointer.empty()) return true;
    const nlohmann::json::json_pointer ptr(kind.tool_pointer);
    return j.contains(ptr) && j.at(ptr) == kind.tool;
  } catch (const std::exception&) {
    return false;  // unreadable or not JSON: not ours
  }
}

std::string PidIn(int fd) {
  char buf[32] = {};
  const ssize_t n = ::pread(fd, buf, sizeof(buf) - 1, 0);
  std::string pid(buf, n > 0 ? static_cast<size_t>(n) : 0);
  while (!pid.empty() && (pid.back() == '\n' || pid.back() == ' ')) pid.pop_back();
  return pid.empty() ? "unknown" : pid;
}
}  // namespace

fs::path NormalizeOutputPath(const fs::path& out, std::string_view flag) {
  if (out.empty()) throw Error(kComponent, StrCat(flag, " is empty"), ErrorKind::kUsage);
  fs::path p = fs::absolute(out).lexically_normal();
  if (!p.has_filename()) p = p.parent_path();  // "avd/" -> "avd"
  if (p == p.root_path()) {
    throw Error(kComponent, StrCat(flag, " '", out.string(), "' names the root folder"),
                ErrorKind::kUsage);
  }
  std::error_code ec;
  const fs::path cwd = Real(fs::current_path(ec));
  if (!ec && PathWithin(Real(p), cwd)) {
    throw Error(
        kComponent,
        StrCat(flag, " '", out.string(), "' is ",
               Real(p) == cwd ? "the folder you are in" : "a folder above the one you are in", " (",
               cwd.string(),
               "): an output folder is replaced whole, which cannot be done from inside it; name "
               "it from outside"),
        ErrorKind::kUsage);
  }
  return p;
}

void CheckNoOverlap(const fs::path& out, const std::vector<fs::path>& inputs,
                    std::string_view flag) {
  const fs::path o = Real(out);
  for (const fs::path& in : inputs) {
    if (in.empty()) continue;
    const fs::path i = Real(in);
    const char* how = o == i             ? "is"
                      : PathWithin(i, o) ? "lies inside"
                      : PathWithin(o, i) ? "holds"
                                         : nullptr;
    if (how) {
      throw Error(kComponent,
                  StrCat(flag, " ", out.string(), " ", how, " the input ", in.string(),
                         ": an output never replaces what the run reads; choose another ", flag));
    }
  }
}

void CheckReplaceable(const fs::path& out, const OutputKind& kind, std::string_view flag) {
  std::error_code ec;
  const fs::file_status st = fs::status(out, ec);
  if (!fs::exists(st)) return;
  const std::string previous = StrCat("a previous ", kind.tool, " ", kind.what);
  const std::string refuse =
      StrCat(" so it is not replaced; choose a new ", flag, " or remove it yourself");
  if (!kind.IsFolder()) {
    if (fs::is_directory(st))
      throw Error(kComponent,
                  StrCat(out.string(), ": is a folder, not ", previous, " file,", refuse));
    if (!IsMarker(out, kind)) {
      throw Error(kComponent, StrCat(out.string(), ": exists and is not ", previous,
                                     " (no \"format\": \"", kind.format, "\"),", refuse));
    }
    return;
  }
  if (!fs::is_directory(st))
    throw Error(kComponent,
                StrCat(out.string(), ": is a file, not ", previous, " folder,", refuse));
  if (fs::is_empty(out, ec)) return;
  if (!IsMarker(out / kind.marker, kind)) {
    throw Error(kComponent,
                StrCat(out.string(), ": holds ", Contents(out), " but is not ", previous, " (no ",
                       kind.marker, " of format ", kind.format, "),", refuse));
  }
}

OutputLock::OutputLock(const fs::path& out) {
  path_ = out;
  path_ += ".lock";
  std::error_code ec;
  if (out.has_parent_path()) fs::create_directories(out.parent_path(), ec);
  for (int attempt = 0; attempt < 100; ++attempt) {
    const int fd = ::open(path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0)
      throw Error(kComponent,
                  StrCat(path_.string(), ": cannot create the lock file: ", std::strerror(errno)));
    if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
      const int err = errno;
      const std::string pid = PidIn(fd);
      ::close(fd);
      if (err == EWOULDBLOCK) {
        throw Error(kComponent,
                    StrCat(out.string(), ": another run is writing it (pid ", pid, ", lock ",
                           path_.string(), "); wait for it to end or stop it"));
      }
      throw Error(kComponent, StrCat(path_.string(), ": cannot lock: ", std::strerror(err)));
    }
    // The holder before us may have removed the file between our open and our lock: then we hold
    // a lock on a file no one else will see. Only the file still at the path counts.
    struct stat held {
    }, now{};
    if (::fstat(fd, &held) == 0 && ::stat(path_.c_str(), &now) == 0 && held.st_ino == now.st_ino &&
        held.st_dev == now.st_dev) {
      const std::string pid = StrCat(::getpid(), "\n");
      if (::ftruncate(fd, 0) != 0 ||
          ::pwrite(fd, pid.data(), pid.size(), 0) != static_cast<ssize_t>(pid.size())) {
        // The lock holds without the pid; a second writer is refused all the same.
      }
      fd_ = fd;
      return;
    }
    ::close(fd);
  }
  throw Error(kComponent,
              StrCat(path_.string(), ": cannot take the lock (it keeps being replaced)"));
}

OutputLock::~OutputLock() {
  if (fd_ >= 0) {
    ::unlink(path_.c_str());  // before the unlock: a waiter then sees the file is gone and retries
    ::close(fd_);
  }
}

namespace {
fs::path PrepareOutput(const fs::path& out, const std::vector<fs::path>& inputs,
                       std::string_view flag) {
  fs::path p = NormalizeOutputPath(out, flag);
  CheckNoOverlap(p, inputs, flag);
  return p;
}
}  // namespace

OutputTarget::OutputTarget(const fs::path& out, const OutputKind& kind,
                           const std::vector<fs::path>& inputs, std::string_view flag)
    : path_(PrepareOutput(out, inputs, flag)), lock_(path_) {
  // Checked under the lock: what is there cannot change under us any more.
  CheckReplaceable(path_, kind, flag);
}

}  // namespace avd
