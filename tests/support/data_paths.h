// Where tests find the shared captures: $FUSION_DATA_DIR, else build/data of the source tree
// (tools/test.sh unpacks ../shared/data there), and the original archives in ../shared/data.
#pragma once

#include <cstdlib>
#include <filesystem>

namespace fusion::testing {

inline std::filesystem::path data_dir() {
  if (const char* env = std::getenv("FUSION_DATA_DIR")) return env;
  return std::filesystem::path(FUSION_SOURCE_DIR) / "build" / "data";
}

inline std::filesystem::path shared_data_dir() {
  return std::filesystem::path(FUSION_SHARED_DIR) / "data";
}

}  // namespace fusion::testing

// Skips the test with a message when the unpacked captures are missing.
#define FUSION_REQUIRE_CAPTURES()                                      \
  do {                                                                 \
    const auto dir = ::fusion::testing::data_dir();                    \
    if (!std::filesystem::exists(dir / "bandai2" / "data") ||          \
        !std::filesystem::exists(dir / "manipnet")) {                  \
      GTEST_SKIP() << "captures not unpacked under " << dir            \
                   << " (tools/test.sh unpacks ../shared/data there)"; \
    }                                                                  \
  } while (0)
