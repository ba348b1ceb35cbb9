#include "body/body_model.h"

#include <gtest/gtest.h>

#include <set>

namespace fusion::body {
namespace {

TEST(DefaultBodyTest, IsLeftRightSymmetric) {
  const auto body = BodyModel::default_body();
  const auto& rest = body->rest_positions();
  const auto& mirror = mirrored_keypoints();
  for (int k = 0; k < kNumKeypoints; ++k) {
    const Eigen::Vector3f m(-rest[mirror[k]].x(), rest[mirror[k]].y(), rest[mirror[k]].z());
    EXPECT_LT((rest[k] - m).norm(), 1e-6f) << keypoint_names()[k];
  }
}

TEST(DefaultBodyTest, HasAdultProportionsInTPose) {
  const auto body = BodyModel::default_body();
  const auto& rest = body->rest_positions();
  EXPECT_GT(body->height_m(), 1.5f);
  EXPECT_LT(body->height_m(), 1.95f);
  // T-pose: arms along X at shoulder height, left on +X, feet forward of the ankles.
  EXPECT_GT(rest[kLeftWrist].x(), 0.4f);
  EXPECT_NEAR(rest[kLeftWrist].y(), rest[kLeftShoulder].y(), 1e-4f);
  EXPECT_GT(rest[kLeftFoot].z(), rest[kLeftAnkle].z());
  EXPECT_LT(rest[kLeftAnkle].y(), -0.7f);
  // Fingers point away from the wrist, the middle finger the longest.
  EXPECT_GT(rest[kLeftMiddleTip].x(), rest[kLeftMiddle1].x());
  EXPECT_GT((rest[kLeftMiddleTip] - rest[kLeftWrist]).norm(),
            (rest[kLeftPinkyTip] - rest[kLeftWrist]).norm());
  // Every bone has length.
  for (int k = 1; k < kNumKeypoints; ++k)
    EXPECT_GT(body->rest_offsets()[k].norm(), 1e-3f) << keypoint_names()[k];
}

TEST(DefaultBodyTest, HasAbout236UniquelyNamedContactSites) {
  const auto body = BodyModel::default_body();
  const auto& sites = body->contact_sites();
  EXPECT_GE(sites.size(), 230u);
  EXPECT_LE(sites.size(), 245u);
  std::set<std::string> names;
  for (const auto& s : sites) {
    EXPECT_TRUE(names.insert(s.name).second) << "duplicate " << s.name;
    EXPECT_LT(s.offset.norm(), 0.35f) << s.name << " on " << keypoint_names()[s.joint];
    EXPECT_EQ(s.vertex, -1);
  }
  for (const char* label : {"right_palm", "left_biceps", "right_elbow_inside", "left_ear",
                            "belly_button", "right_index_tip", "left_knee", "upper_back"}) {
    EXPECT_GE(body->find_site(label), 0) << label;
  }
  EXPECT_EQ(body->find_site("nowhere"), -1);
}

TEST(DefaultBodyTest, PalmSitesFaceDownAndBackOfHandUp) {
  const auto body = BodyModel::default_body();
  const auto& sites = body->contact_sites();
  const auto& palm = sites[static_cast<size_t>(body->find_site("left_palm"))];
  const auto& back = sites[static_cast<size_t>(body->find_site("left_back_of_hand"))];
  EXPECT_LT(palm.offset.y(), back.offset.y());
}

}  // namespace
}  // namespace fusion::body
