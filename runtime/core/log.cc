#include "core/log.h"

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <mutex>
#include <string>

namespace fusion::log {
namespace {

Level initial_level() {
  Level level = Level::kInfo;
  if (const char* env = std::getenv("FUSION_LOG_LEVEL")) parse_level(env, &level);
  return level;
}

std::atomic<Level>& current_level() {
  static std::atomic<Level> level{initial_level()};
  return level;
}

std::mutex& output_mutex() {
  static std::mutex mutex;
  return mutex;
}

const char* level_tag(Level level) {
  switch (level) {
    case Level::kDebug:
      return "D";
    case Level::kInfo:
      return "I";
    case Level::kWarning:
      return "W";
    case Level::kError:
      return "E";
    case Level::kOff:
      return "-";
  }
  return "?";
}

}  // namespace

void set_level(Level level) { current_level().store(level, std::memory_order_relaxed); }
Level level() { return current_level().load(std::memory_order_relaxed); }
bool enabled(Level level) { return level >= current_level().load(std::memory_order_relaxed); }

bool parse_level(std::string_view text, Level* level) {
  static constexpr std::pair<std::string_view, Level> kNames[] = {{"debug", Level::kDebug},
                                                                  {"info", Level::kInfo},
                                                                  {"warning", Level::kWarning},
                                                                  {"error", Level::kError},
                                                                  {"off", Level::kOff}};
  for (const auto& [name, value] : kNames) {
    if (text == name) {
      *level = value;
      return true;
    }
  }
  return false;
}

void write(Level level, std::string_view component, std::string_view text) {
  // Wall-clock time with milliseconds, UTC, so lines from several processes sort together.
  const auto now = std::chrono::system_clock::now();
  const std::time_t seconds = std::chrono::system_clock::to_time_t(now);
  const int millis = static_cast<int>(
      std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000);
  std::tm utc{};
  gmtime_r(&seconds, &utc);
  char stamp[32];
  std::strftime(stamp, sizeof(stamp), "%H:%M:%S", &utc);

  const std::lock_guard<std::mutex> lock(output_mutex());
  std::fprintf(stderr, "%s.%03d %s [%.*s] %.*s\n", stamp, millis, level_tag(level),
               static_cast<int>(component.size()), component.data(), static_cast<int>(text.size()),
               text.data());
}

}  // namespace fusion::log
