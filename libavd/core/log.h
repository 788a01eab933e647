// Minimal leveled logging to stderr. Libraries report problems by throwing avd::Error; the log is
// for warnings a user should see and for --verbose detail.
#pragma once

#include <string_view>

namespace avd {

enum class LogLevel { kQuiet = 0, kError = 1, kWarning = 2, kInfo = 3, kDebug = 4 };

void SetLogLevel(LogLevel level);
LogLevel GetLogLevel();

// Writes "component: message" to stderr when `level` is enabled. Thread-safe.
void Log(LogLevel level, std::string_view component, std::string_view message);

inline void LogWarning(std::string_view component, std::string_view message) {
  Log(LogLevel::kWarning, component, message);
}
inline void LogInfo(std::string_view component, std::string_view message) {
  Log(LogLevel::kInfo, component, message);
}

}  // namespace avd
