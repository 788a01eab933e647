#include "fuzz_support.h"

#include <cxxabi.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <fstream>
#include <memory>
#include <string_view>
#include <typeinfo>

namespace avd::fuzz {
namespace {

std::string Demangle(const std::type_info* type) {
  if (!type) return "(unknown type)";
  int status = 0;
  std::unique_ptr<char, decltype(&std::free)> name(
      abi::__cxa_demangle(type->name(), nullptr, nullptr, &status), &std::free);
  return status == 0 && name ? name.get() : type->name();
}

void RemoveScratch() {
  // AVD_FUZZ_KEEP=1 keeps the files an input made (a split file to h5dump, say).
  if (std::getenv("AVD_FUZZ_KEEP")) {
    std::fprintf(stderr, "avd-fuzz: kept %s\n", ScratchDir().c_str());
    return;
  }
  std::error_code ec;
  std::filesystem::remove_all(ScratchDir(), ec);
}

}  // namespace

const std::filesystem::path& ScratchDir() {
  static const std::filesystem::path dir = [] {
    const char* tmp = std::getenv("TMPDIR");
    std::string pattern = std::string(tmp && *tmp ? tmp : "/tmp") + "/avd-fuzz-XXXXXX";
    if (!::mkdtemp(pattern.data())) {
      std::perror("avd-fuzz: mkdtemp");
      std::abort();
    }
    return std::filesystem::path(pattern);
  }();
  static const bool cleanup = [] { return std::atexit(RemoveScratch) == 0; }();
  (void)cleanup;
  return dir;
}

std::filesystem::path WriteScratch(const std::string& name, const uint8_t* data, size_t size) {
  const std::filesystem::path path = ScratchDir() / name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  if (!out) {
    std::fprintf(stderr, "avd-fuzz: cannot write %s\n", path.c_str());
    std::abort();  // the harness's own failure, not the library's
  }
  return path;
}

void ReportUnexpectedException() {
  const std::string type = Demangle(abi::__cxa_current_exception_type());
  std::string what = "(not a std::exception)";
  try {
    throw;
  } catch (const std::exception& e) {
    what = e.what();
  } catch (...) {
  }
  const std::string message = type + " escaped (not avd::Error): " + what;
  if (const char* ignore = std::getenv("AVD_FUZZ_IGNORE")) {
    std::string_view rest(ignore);
    while (!rest.empty()) {
      const std::string_view part = rest.substr(0, rest.find('|'));
      if (!part.empty() && message.find(part) != std::string::npos) return;
      rest.remove_prefix(std::min(rest.size(), part.size() + 1));
    }
  }
  std::fprintf(stderr, "avd-fuzz: FINDING: %s\n", message.c_str());
  std::fflush(stderr);
  __builtin_trap();
}

void NoteExpectedError(const avd::Error& e) {
  static const bool verbose = std::getenv("AVD_FUZZ_VERBOSE") != nullptr;
  if (verbose) std::fprintf(stderr, "avd-fuzz: expected error: %s\n", e.what());
}

void Expect(bool ok, const char* what) {
  if (ok) return;
  std::fprintf(stderr, "avd-fuzz: FINDING: broken invariant: %s\n", what);
  std::fflush(stderr);
  __builtin_trap();
}

}  // namespace avd::fuzz
