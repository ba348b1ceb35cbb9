#include "data/object_capture.h"

#include <gtest/gtest.h>

#include <fstream>

#include "body/skeleton.h"
#include "support/data_paths.h"
#include "support/temp_dir.h"

namespace fusion::data {
namespace {

using Eigen::Vector3d;

std::string write(const std::filesystem::path& p, const std::string& text) {
  std::ofstream(p) << text;
  return p.string();
}

TEST(ObjectTrajectory, ReadsBvhRootChannelsInTheGivenUnitsAndResamples) {
  testing::ScopedTempDir dir;
  // 5 frames at 120 fps: 1 dm a frame along X, turning 90 degrees about Y by the last.
  std::string bvh =
      "HIERARCHY\nROOT cup\n{\n OFFSET 0 0 0\n CHANNELS 6 Xposition Yposition Zposition "
      "Yrotation Xrotation Zrotation\n End Site\n {\n  OFFSET 0 0 0\n }\n}\nMOTION\nFrames: 5\n"
      "Frame Time: 0.008333333\n";
  for (int f = 0; f < 5; ++f)
    bvh += std::to_string(f) + " 3 0 " + std::to_string(22.5 * f) + " 0 0\n";
  Result<ObjectTrajectory> t = load_object_trajectory(write(dir.path() / "cup.bvh", bvh), 0.1, 30);
  ASSERT_TRUE(t.ok()) << t.status().message();
  EXPECT_EQ(t.value().name, "cup");
  ASSERT_EQ(t.value().poses.size(), 2u);  // 0 and 1/30 s
  EXPECT_NEAR(t.value().poses[1].translation().x(), 0.4, 1e-6);
  EXPECT_NEAR(t.value().poses[1].translation().y(), 0.3, 1e-6);
  const Vector3d x = t.value().poses[1].linear() * Vector3d::UnitX();
  EXPECT_NEAR(x.z(), -1, 1e-6);  // +X turned 90 degrees about Y

  Result<ObjectTrajectory> none = load_object_trajectory(
      write(dir.path() / "bad.bvh",
            "HIERARCHY\nROOT a\n{\n OFFSET 0 0 0\n CHANNELS 3 Zrotation Xrotation Yrotation\n End "
            "Site\n {\n  OFFSET 0 0 0\n }\n}\nMOTION\nFrames: 1\nFrame Time: 0.01\n0 0 0\n"),
      1, 30);
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.status().message().find("bad.bvh: no root joint with 3 position and 3 rotation"),
            std::string::npos)
      << none.status().message();
}

TEST(ObjectTrajectory, ReadsJsonAndNamesTheBadField) {
  testing::ScopedTempDir dir;
  Result<ObjectTrajectory> t = load_object_trajectory(
      write(dir.path() / "o.json",
            R"({"fps": 60, "poses": [{"position": [0, 1, 0], "rotation": [1, 0, 0, 0]},
                {"position": [0.1, 1, 0], "rotation": [1, 0, 0, 0]},
                {"position": [0.2, 1, 0], "rotation": [1, 0, 0, 0]}]})"),
      1, 30);
  ASSERT_TRUE(t.ok()) << t.status().message();
  ASSERT_EQ(t.value().poses.size(), 2u);
  EXPECT_NEAR(t.value().poses[1].translation().x(), 0.2, 1e-9);

  auto expect_error = [&](const std::string& json, const std::string& fragment) {
    Result<ObjectTrajectory> r = load_object_trajectory(write(dir.path() / "x.json", json), 1, 30);
    ASSERT_FALSE(r.ok()) << json;
    EXPECT_NE(r.status().message().find(fragment), std::string::npos) << r.status().message();
  };
  expect_error("{", "not JSON");
  expect_error(R"({"poses": []})", "fps");
  expect_error(R"({"fps": 30, "poses": []})", "poses: expected a non-empty array");
  expect_error(R"({"fps": 30, "poses": [{"position": [0, 1], "rotation": [1, 0, 0, 0]}]})",
               "poses[0].position: expected 3 numbers");
  expect_error(R"({"fps": 30, "poses": [{"position": [0, 1, 0], "rotation": [2, 0, 0, 0]}]})",
               "poses[0].rotation: expected a unit quaternion");
}

TEST(ObjectCapture, AManipNetSessionGivesHandsBesideTheObjectPlacedBeforeABody) {
  FUSION_REQUIRE_CAPTURES();
  const auto model = body::BodyModel::default_body();
  Result<ObjectCapture> c =
      load_object_capture(testing::data_dir() / "manipnet" / "teapot2", model, 30);
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_EQ(c.value().name, "teapot2");
  EXPECT_EQ(c.value().object.name, "teapot2");
  EXPECT_EQ(c.value().hands.size(), c.value().object.poses.size());
  EXPECT_NEAR(static_cast<double>(c.value().hands.size()), 4000 / 4.0, 2);
  // Middle fingertips 5-25 cm from their wrist (curled to straight), the body's hand size.
  for (const auto& frame : c.value().hands)
    for (int side = 0; side < 2; ++side) {
      const Vector3d wrist = frame[static_cast<size_t>(side * kHandKeypoints)];
      const Vector3d middle_tip = frame[static_cast<size_t>(side * kHandKeypoints + 18)];
      EXPECT_GT((middle_tip - wrist).norm(), 0.05);
      EXPECT_LT((middle_tip - wrist).norm(), 0.25);
    }
  // The hands are in the object's neighbourhood (within 60 cm) every frame.
  for (size_t f = 0; f < c.value().hands.size(); f += 25) {
    const Vector3d o = c.value().object.poses[f].translation();
    const double nearest = std::min((c.value().hands[f][0] - o).norm(),
                                    (c.value().hands[f][kHandKeypoints] - o).norm());
    EXPECT_LT(nearest, 0.6) << "frame " << f;
  }
  const ObjectCapture placed = transformed(c.value(), place_scene(c.value()));
  const Vector3d left = placed.hands[0][0], right = placed.hands[0][kHandKeypoints];
  EXPECT_GT(left.x(), right.x());  // the left hand on the body's left (+X)
  EXPECT_NEAR(left.z(), right.z(), 1e-9);
  const Vector3d mid = 0.5 * (left + right);
  EXPECT_NEAR(mid.y(), 0.9, 1e-9);
  EXPECT_NEAR(mid.z(), 0.35, 1e-9);
  EXPECT_NEAR(mid.x(), 0, 1e-9);
}

TEST(ObjectCapture, AFolderThatIsNotASessionSaysSo) {
  testing::ScopedTempDir dir;
  Result<ObjectCapture> c =
      load_object_capture(dir.path().string(), body::BodyModel::default_body(), 30);
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("not a ManipNet session"), std::string::npos);
}

TEST(HandKeypoints, WristFingersThenTips) {
  const auto left = hand_keypoints(true), right = hand_keypoints(false);
  EXPECT_EQ(left[0], body::kLeftWrist);
  EXPECT_EQ(left[1], body::kLeftIndex1);
  EXPECT_EQ(left[16], body::kLeftThumbTip);
  EXPECT_EQ(right[0], body::kRightWrist);
  EXPECT_EQ(right[20], body::kRightPinkyTip);
}

}  // namespace
}  // namespace fusion::data
