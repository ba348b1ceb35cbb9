// Process-wide logging to stderr: one line per message, "time level [component] text".
//
// Thread-safe: lines from different threads never interleave. Secrets must never be passed here.
#pragma once

#include <string_view>

#include "core/strings.h"

namespace fusion::log {

enum class Level { kDebug = 0, kInfo = 1, kWarning = 2, kError = 3, kOff = 4 };

// Messages below `level` are dropped. Default kInfo; FUSION_LOG_LEVEL=debug|info|warning|error|off
// in the environment sets the initial value.
void set_level(Level level);
Level level();
bool enabled(Level level);

// Parses "debug", "info", "warning", "error" or "off"; returns false on anything else.
bool parse_level(std::string_view text, Level* level);

// Writes one line. Prefer the helpers below.
void write(Level level, std::string_view component, std::string_view text);

template <typename... Args>
void debug(std::string_view component, const Args&... args) {
  if (enabled(Level::kDebug)) write(Level::kDebug, component, cat(args...));
}
template <typename... Args>
void info(std::string_view component, const Args&... args) {
  if (enabled(Level::kInfo)) write(Level::kInfo, component, cat(args...));
}
template <typename... Args>
void warning(std::string_view component, const Args&... args) {
  if (enabled(Level::kWarning)) write(Level::kWarning, component, cat(args...));
}
template <typename... Args>
void error(std::string_view component, const Args&... args) {
  if (enabled(Level::kError)) write(Level::kError, component, cat(args...));
}

}  // namespace fusion::log
