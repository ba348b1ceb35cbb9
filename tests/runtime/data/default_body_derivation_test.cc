#include "data/default_body_derivation.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>

#include "body/body_model.h"

namespace fusion::data {
namespace {

namespace fs = std::filesystem;

// The unpacked captures: $FUSION_DATA_DIR, else build/data of the source tree.
fs::path data_dir() {
  if (const char* env = std::getenv("FUSION_DATA_DIR")) return env;
  return fs::path(FUSION_SOURCE_DIR) / "build" / "data";
}

TEST(DefaultBodyDerivationTest, ReproducesTheCommittedDefaultBody) {
  const fs::path dir = data_dir();
  if (!fs::exists(dir / "bandai2" / "data") || !fs::exists(dir / "manipnet")) {
    GTEST_SKIP() << "captures not unpacked under " << dir
                 << " (tools/test.sh unpacks ../shared/data there)";
  }
  DefaultBodyDerivationParams params;
  params.bandai_dir = (dir / "bandai2").string();
  params.manipnet_dir = (dir / "manipnet").string();
  const auto derived = derive_default_body(params);
  ASSERT_TRUE(derived.ok()) << derived.status().to_string();
  const auto& committed = body::default_rest_positions();
  for (int k = 0; k < body::kNumKeypoints; ++k) {
    EXPECT_LT((derived->rest_positions[k] - committed[k]).norm(), 1e-6f)
        << body::keypoint_names()[k] << ": rerun fusion-derive-body";
  }
}

TEST(DefaultBodyDerivationTest, MissingDataSaysWhatToUnpack) {
  DefaultBodyDerivationParams params;
  params.bandai_dir = "/nonexistent/bandai2";
  params.manipnet_dir = "/nonexistent/manipnet";
  const auto derived = derive_default_body(params);
  ASSERT_FALSE(derived.ok());
  EXPECT_NE(derived.status().message().find("bandai2-bvh.tar.xz"), std::string::npos);
}

}  // namespace
}  // namespace fusion::data
