#include "libavd/cli/tool.h"

#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <string>

#include "libavd/core/error.h"
#include "libavd/core/log.h"
#include "libavd/core/version.h"

namespace avd::cli {
namespace {
// libstdc++ says "filesystem error: cannot create directories: Permission denied [/x/y]"; we say
// "/x/y: cannot create directories: Permission denied", the path first as in every other error.
std::string FilesystemMessage(const std::filesystem::filesystem_error& e) {
  std::string what = e.what();
  const std::string prefix = "filesystem error: ";
  if (what.rfind(prefix, 0) == 0) what = what.substr(prefix.size());
  if (const auto cut = what.find(" ["); cut != std::string::npos) what = what.substr(0, cut);
  std::string paths = e.path1().string();
  if (!e.path2().empty()) paths += " -> " + e.path2().string();
  return paths.empty() ? what : paths + ": " + what;
}
}  // namespace

int RunTool(const std::string& name, const std::string& description, int argc, char** argv,
            const std::function<void(CLI::App&)>& configure, const std::function<int()>& run) {
  CLI::App app(description, name);
  app.set_version_flag("--version", name + " " + VersionString());
  int verbosity = 0;
  bool quiet = false;
  app.add_flag("-v,--verbose", verbosity, "More detail on stderr (repeat for debug)");
  app.add_flag("-q,--quiet", quiet, "Only errors on stderr");
  // Common flags (-q, -v) are accepted after a subcommand too: `avd-build merge a b --out m -q`.
  app.fallthrough();
  try {
    configure(app);
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version end here too, with exit code 0.
    const int code = app.exit(e);
    return code == 0 ? 0 : static_cast<int>(ExitCode::kUsage);
  } catch (const Error& e) {
    std::fprintf(stderr, "%s: error: %s\n", name.c_str(), e.what());
    return static_cast<int>(ExitCode::kUsage);
  }
  SetLogLevel(quiet            ? LogLevel::kError
              : verbosity >= 2 ? LogLevel::kDebug
              : verbosity == 1 ? LogLevel::kInfo
                               : LogLevel::kWarning);
  try {
    return run();
  } catch (const Error& e) {
    std::fprintf(stderr, "%s: error: %s\n", name.c_str(), e.what());
    return static_cast<int>(e.kind() == ErrorKind::kUsage ? ExitCode::kUsage : ExitCode::kFailure);
  } catch (const std::filesystem::filesystem_error& e) {
    std::fprintf(stderr, "%s: error: %s\n", name.c_str(), FilesystemMessage(e).c_str());
    return static_cast<int>(ExitCode::kFailure);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s: internal error: %s\n", name.c_str(), e.what());
    return static_cast<int>(ExitCode::kFailure);
  }
}

}  // namespace avd::cli
