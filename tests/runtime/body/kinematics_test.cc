#include "body/kinematics.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "body/kinematics_torch.h"
#include "core/rotation_torch.h"

namespace fusion::body {
namespace {

class KinematicsTest : public ::testing::Test {
 protected:
  void SetUp() override { torch::manual_seed(11); }
  std::shared_ptr<const BodyModel> body_ = BodyModel::default_body();
};

TEST_F(KinematicsTest, RestPoseReproducesRestPositions) {
  FkFrame frame;
  Pose pose = Pose::rest();
  pose.translation = Eigen::Vector3f(0.5f, 1.0f, -2.0f);
  forward_kinematics(*body_, pose, &frame);
  for (int k = 0; k < kNumKeypoints; ++k) {
    EXPECT_LT((frame.positions[k] - body_->rest_positions()[k] - pose.translation).norm(), 1e-6f);
  }
}

TEST_F(KinematicsTest, TorchMatchesEigenOnRandomPoses) {
  const int64_t frames = 32;
  const auto aa = torch::randn({frames, kNumJoints, 3}) * 0.8;
  const auto trans = torch::randn({frames, 3});
  const TorchBody tb(*body_);
  const auto fk = forward_kinematics(tb, axis_angle_to_matrix(aa), trans);
  ASSERT_EQ(fk.positions.sizes(), (std::vector<int64_t>{frames, kNumKeypoints, 3}));
  const auto sites = site_positions(tb, fk);

  double worst = 0, worst_site = 0;
  FkFrame frame;
  for (int64_t f = 0; f < frames; ++f) {
    Pose pose;
    for (int c = 0; c < 3; ++c) pose.translation[c] = trans[f][c].item<float>();
    for (int j = 0; j < kNumJoints; ++j)
      for (int c = 0; c < 3; ++c) pose.axis_angle[j][c] = aa[f][j][c].item<float>();
    forward_kinematics(*body_, pose, &frame);
    for (int k = 0; k < kNumKeypoints; ++k)
      for (int c = 0; c < 3; ++c)
        worst =
            std::max(worst, std::abs(fk.positions[f][k][c].item<double>() - frame.positions[k][c]));
    for (size_t s = 0; s < body_->contact_sites().size(); ++s) {
      const Eigen::Vector3f p = site_position(body_->contact_sites()[s], frame);
      for (int c = 0; c < 3; ++c)
        worst_site = std::max(worst_site,
                              std::abs(sites[f][static_cast<int64_t>(s)][c].item<double>() - p[c]));
    }
  }
  EXPECT_LT(worst, 1e-5);
  EXPECT_LT(worst_site, 1e-5);
}

TEST_F(KinematicsTest, KeypointTensorStacksEachFramesKeypointsInOrder) {
  const int64_t frames = 5;
  const auto aa = torch::randn({frames, kNumJoints, 3}) * 0.8;
  const auto trans = torch::randn({frames, 3});
  std::vector<Pose> poses(frames);
  for (int64_t f = 0; f < frames; ++f) {
    for (int c = 0; c < 3; ++c) poses[f].translation[c] = trans[f][c].item<float>();
    for (int j = 0; j < kNumJoints; ++j)
      for (int c = 0; c < 3; ++c) poses[f].axis_angle[j][c] = aa[f][j][c].item<float>();
  }
  const auto batched = forward_kinematics(TorchBody(*body_), axis_angle_to_matrix(aa), trans);
  const at::Tensor stacked = keypoint_tensor(*body_, poses);
  ASSERT_EQ(stacked.sizes(), (std::vector<int64_t>{frames, kNumKeypoints, 3}));
  EXPECT_LT((stacked - batched.positions).abs().max().item<double>(), 1e-5);
  EXPECT_EQ(keypoint_tensor(std::vector<Keypoints>{}).size(0), 0);
}

TEST_F(KinematicsTest, TorchGradientMatchesFiniteDifference) {
  const TorchBody tb(*body_, torch::kFloat64);
  auto aa = (torch::randn({2, kNumJoints, 3}, torch::kFloat64) * 0.5).requires_grad_(true);
  const auto trans = torch::randn({2, 3}, torch::kFloat64);
  const auto weights = torch::randn({2, kNumKeypoints, 3}, torch::kFloat64);
  auto loss = [&](const torch::Tensor& x) {
    return (forward_kinematics(tb, axis_angle_to_matrix(x), trans).positions * weights).sum();
  };
  loss(aa).backward();
  const auto grad = aa.grad();
  const double h = 1e-6;
  for (const auto& [f, j, c] : {std::tuple{0, 0, 1}, std::tuple{1, 3, 0}, std::tuple{0, 18, 2},
                                std::tuple{1, 40, 1}, std::tuple{0, 53, 0}}) {
    auto plus = aa.detach().clone(), minus = aa.detach().clone();
    plus[f][j][c] += h;
    minus[f][j][c] -= h;
    const double numeric = (loss(plus).item<double>() - loss(minus).item<double>()) / (2 * h);
    EXPECT_NEAR(grad[f][j][c].item<double>(), numeric, 1e-6) << "joint " << j;
  }
}

TEST_F(KinematicsTest, BendingTheElbowMovesOnlyTheForearmAndHand) {
  Pose pose = Pose::rest();
  pose.axis_angle[kLeftElbow] = Eigen::Vector3f(0, -1.2f, 0);
  FkFrame bent, rest;
  forward_kinematics(*body_, pose, &bent);
  forward_kinematics(*body_, Pose::rest(), &rest);
  EXPECT_LT((bent.positions[kLeftElbow] - rest.positions[kLeftElbow]).norm(), 1e-6f);
  EXPECT_GT((bent.positions[kLeftWrist] - rest.positions[kLeftWrist]).norm(), 0.1f);
  EXPECT_LT((bent.positions[kRightWrist] - rest.positions[kRightWrist]).norm(), 1e-6f);
  // The forearm keeps its length.
  EXPECT_NEAR((bent.positions[kLeftWrist] - bent.positions[kLeftElbow]).norm(),
              (rest.positions[kLeftWrist] - rest.positions[kLeftElbow]).norm(), 1e-5f);
}

}  // namespace
}  // namespace fusion::body
