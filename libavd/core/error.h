// The one error type of the suite (design §2, style: PDAL's Stage::throwError).
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>

namespace avd {

// Exit codes every tool uses.
enum class ExitCode : int {
  kOk = 0,        // everything done
  kFailure = 1,   // the run failed (bad input, I/O error, internal error)
  kUsage = 2,     // the command line or an option value is wrong
  kRejected = 3,  // the run finished but some inputs were rejected (listed in its output)
};

// Whether an error is the caller's misuse (an option value) or a failure of the run itself.
enum class ErrorKind { kFailure, kUsage };

// Every message starts with the component that raised it, e.g.
//   "media.reader: clip.mov: truncated file: stream 0 ends at byte 88213"
// Libraries throw; each tool catches once and maps the kind to an exit code.
class Error : public std::runtime_error {
 public:
  Error(std::string component, std::string message, ErrorKind kind = ErrorKind::kFailure);

  const std::string& component() const noexcept { return component_; }
  // The message without the component prefix.
  const std::string& message() const noexcept { return message_; }
  ErrorKind kind() const noexcept { return kind_; }

 private:
  std::string component_;
  std::string message_;
  ErrorKind kind_;
};

// Concatenates anything streamable; doubles keep enough digits to show microseconds of a clip.
template <typename... Args>
std::string StrCat(const Args&... args) {
  std::ostringstream out;
  out.precision(10);
  (out << ... << args);
  return out.str();
}

// Throws a usage Error when `ok` is false. The building block of every Options::Check().
inline void CheckOption(bool ok, std::string_view component, std::string_view message) {
  if (!ok) throw Error(std::string(component), std::string(message), ErrorKind::kUsage);
}

}  // namespace avd
