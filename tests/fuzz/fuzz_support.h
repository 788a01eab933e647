// Shared by the fuzz targets: a scratch folder per process for the readers that take a path,
// and the rule every target follows: an avd::Error is the expected answer to bad input, any
// other exception escaping a library entry point is a finding (trapped, so that libFuzzer and
// the replay tests report it like a crash).
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

#include "libavd/core/error.h"

namespace avd::fuzz {

// A folder of this process under $TMPDIR (or /tmp), made on first use, removed at exit unless
// AVD_FUZZ_KEEP is set.
const std::filesystem::path& ScratchDir();

// Writes `size` bytes to ScratchDir()/name (replacing it) and returns the path.
std::filesystem::path WriteScratch(const std::string& name, const uint8_t* data, size_t size);

// Prints the escaping exception's type and what() and traps, unless the message contains one of
// the '|'-separated texts of $AVD_FUZZ_IGNORE: fuzzing past a known, still open finding.
void ReportUnexpectedException();

// Prints the error when $AVD_FUZZ_VERBOSE is set (why a seed is rejected, say).
void NoteExpectedError(const avd::Error& e);

// Runs `body`; returns false when it threw (an avd::Error, or an ignored finding), true when it
// returned normally.
template <class Body>
bool Guarded(Body&& body) {
  try {
    body();
    return true;
  } catch (const avd::Error& e) {
    NoteExpectedError(e);
    return false;
  } catch (...) {
    ReportUnexpectedException();
    return false;
  }
}

// Traps with `what` when `ok` is false: a broken invariant of a reader's result.
void Expect(bool ok, const char* what);

}  // namespace avd::fuzz
