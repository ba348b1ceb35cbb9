#include "body/skeleton.h"

#include <gtest/gtest.h>

#include <set>
#include <string>

namespace fusion::body {
namespace {

TEST(SkeletonTest, ParentsPrecedeChildren) {
  const auto& parents = keypoint_parents();
  EXPECT_EQ(parents[0], -1);
  for (int k = 1; k < kNumKeypoints; ++k) {
    EXPECT_GE(parents[k], 0);
    EXPECT_LT(parents[k], k);
  }
}

TEST(SkeletonTest, FingertipsHangOffDistalJoints) {
  const auto& names = keypoint_names();
  for (int k = kNumJoints; k < kNumKeypoints; ++k) {
    std::string tip(names[k]);
    const std::string distal =
        tip.substr(0, tip.size() - 4) + "3";  // "left_thumb_tip" -> "left_thumb3"
    EXPECT_EQ(names[keypoint_parents()[k]], distal);
  }
}

TEST(SkeletonTest, NamesAreUniqueAndFound) {
  std::set<std::string_view> seen(keypoint_names().begin(), keypoint_names().end());
  EXPECT_EQ(seen.size(), static_cast<size_t>(kNumKeypoints));
  EXPECT_EQ(find_keypoint("right_wrist"), kRightWrist);
  EXPECT_EQ(find_keypoint("left_pinky_tip"), kLeftPinkyTip);
  EXPECT_EQ(find_keypoint("tail"), -1);
}

TEST(SkeletonTest, MirrorSwapsSidesAndIsAnInvolution) {
  const auto& mirror = mirrored_keypoints();
  EXPECT_EQ(mirror[kLeftHip], kRightHip);
  EXPECT_EQ(mirror[kRightThumb3], kLeftThumb3);
  EXPECT_EQ(mirror[kHead], kHead);
  for (int k = 0; k < kNumKeypoints; ++k) EXPECT_EQ(mirror[mirror[k]], k);
}

}  // namespace
}  // namespace fusion::body
