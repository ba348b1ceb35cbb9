#include "dno/object_task.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <cmath>

#include "body/kinematics.h"
#include "body/skeleton.h"

namespace fusion::dno {
namespace {

using Eigen::Isometry3d;
using Eigen::Vector3d;

const body::BodyModel& body() { return *body::BodyModel::default_body(); }

void expect_error(const std::string& json, const std::string& fragment) {
  Result<Grasp> g = parse_grasp(json, "grasp.json");
  ASSERT_FALSE(g.ok()) << json;
  EXPECT_NE(g.status().message().find(fragment), std::string::npos) << g.status().message();
  EXPECT_EQ(g.status().message().rfind("grasp.json", 0), 0u) << g.status().message();
}

// An object that slides along +X and turns about Y, 1 cm and 2 degrees a frame.
std::vector<Isometry3d> moving_object(int frames) {
  std::vector<Isometry3d> poses;
  for (int f = 0; f < frames; ++f) {
    Isometry3d t = Isometry3d::Identity();
    t.linear() = Eigen::AngleAxisd(f * M_PI / 90, Vector3d::UnitY()).toRotationMatrix();
    t.translation() = Vector3d(0.01 * f, 1.0, 0.4);
    poses.push_back(t);
  }
  return poses;
}

TEST(Grasp, ParsesRoundTripsAndMovesWithTheObject) {
  const auto object = moving_object(20);
  const std::vector<int> keys = {body::kRightWrist, body::kRightIndexTip};
  const std::vector<Vector3d> world = {{0.05, 1.0, 0.4}, {0.12, 1.02, 0.41}};
  const Grasp g = grasp_from_points(5, keys, world, object[5]);
  // At the grasp frame the held points are where they were taken; later they follow the object.
  const auto at_grasp = held_positions(g, object[5]);
  for (size_t k = 0; k < keys.size(); ++k) EXPECT_LT((at_grasp[k] - world[k]).norm(), 1e-9);
  const auto later = held_positions(g, object[15]);
  EXPECT_NEAR((later[0] - later[1]).norm(), (world[0] - world[1]).norm(), 1e-9);
  EXPECT_GT((later[0] - world[0]).norm(), 0.05);

  Result<Grasp> again = parse_grasp(grasp_json(g), "x");
  ASSERT_TRUE(again.ok()) << again.status().message();
  EXPECT_EQ(again.value().frame, 5);
  ASSERT_EQ(again.value().keypoints.size(), 2u);
  for (size_t k = 0; k < keys.size(); ++k) {
    const auto it =
        std::find(again.value().keypoints.begin(), again.value().keypoints.end(), g.keypoints[k]);
    ASSERT_NE(it, again.value().keypoints.end());
    const size_t i = static_cast<size_t>(it - again.value().keypoints.begin());
    EXPECT_LT((again.value().local[i] - g.local[k]).norm(), 1e-9);
  }
}

TEST(Grasp, MalformedGraspsSayWhatIsWrong) {
  expect_error("{oops", "not JSON");
  expect_error("[1]", "expected an object");
  expect_error(R"({"points": {"right_wrist": [0, 0, 0]}})", "frame");
  expect_error(R"({"frame": -1, "points": {"right_wrist": [0, 0, 0]}})", "frame");
  expect_error(R"({"frame": 3, "points": {}})", "points");
  expect_error(R"({"frame": 3, "points": {"right_wirst": [0, 0, 0]}})",
               "points.right_wirst: unknown keypoint (did you mean right_wrist");
  expect_error(R"({"frame": 3, "points": {"right_wrist": [0, 0]}})", "points.right_wrist");
  expect_error(R"({"frame": 3, "points": {"right_wrist": [0, "a", 0]}})", "3 finite numbers");
}

TEST(ObjectTask, TargetsHoldFromTheGraspFrameOnly) {
  const int frames = 12;
  const auto object = moving_object(frames);
  const Grasp g = grasp_from_points(4, {body::kRightWrist, body::kRightThumbTip},
                                    {{0.05, 1.0, 0.4}, {0.1, 1.0, 0.45}}, object[4]);
  const Task task = object_task(object, g, body());
  const auto close_term =
      std::find_if(task.begin(), task.end(), [](const auto& o) { return o->name() == "close"; });
  ASSERT_NE(close_term, task.end());
  EXPECT_TRUE(std::any_of(task.begin(), task.end(),
                          [](const auto& o) { return o->name() == "penetration"; }));

  // Keypoints exactly on the held points from frame 4, anywhere before it: no loss.
  at::Tensor positions = at::rand({1, frames, body::kNumKeypoints, 3});
  for (int f = g.frame; f < frames; ++f) {
    const auto held = held_positions(g, object[static_cast<size_t>(f)]);
    for (size_t k = 0; k < held.size(); ++k)
      for (int a = 0; a < 3; ++a)
        positions[0][f][g.keypoints[k]][a] = static_cast<float>(held[k][a]);
  }
  Evaluation e;
  e.decoded.fk.positions = positions;
  EXPECT_LT((*close_term)->loss(e).item<double>(), 1e-6);
  // 3 cm off on one axis at one held frame: the mean L1 over held entries sees it.
  positions[0][frames - 1][body::kRightWrist][0] += 0.03f;
  const double loss = (*close_term)->loss(e).item<double>();
  EXPECT_NEAR(loss, 0.03 / (2 * (frames - g.frame)), 1e-6);
}

TEST(ObjectTask, FingerPenetrationSeesAFingerInsideTheBodyOnly) {
  body::FkFrame fk;
  body::forward_kinematics(body(), body::Pose::rest(), &fk);
  EXPECT_LT(finger_penetration_m(body(), fk.positions, {0, 1}), 0.005);  // T-pose: fingers free
  // The right index tip on the pelvis: as deep as the capsule there is wide (at least 5 cm).
  auto inside = fk.positions;
  inside[body::kRightIndexTip] = fk.positions[body::kSpine1];
  EXPECT_GT(finger_penetration_m(body(), inside, {1}), 0.05);
  EXPECT_LT(finger_penetration_m(body(), inside, {0}), 0.005);  // the other hand is not asked
}

}  // namespace
}  // namespace fusion::dno
