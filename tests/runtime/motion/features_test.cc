#include "motion/features.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>

#include "body/skeleton.h"
#include "core/rotation_torch.h"

namespace fusion::motion {
namespace {

using body::kNumJoints;

// A long, smooth, walking-and-turning motion: every joint swings on its own sinusoid, the root
// turns a full circle and travels.
WorldMotion smooth_motion(int64_t frames, torch::Dtype dtype) {
  const auto t = torch::arange(frames, dtype).unsqueeze(-1) / 30.0;  // (T, 1) seconds
  const auto phase = torch::rand({1, kNumJoints * 3}, dtype) * 6.28;
  const auto freq = 0.3 + torch::rand({1, kNumJoints * 3}, dtype) * 1.5;
  auto aa = (0.4 * torch::sin(freq * t + phase)).view({frames, kNumJoints, 3});
  // Root: yaw sweeping over more than 2 pi plus small tilt.
  const auto yaw = 0.8 * t.squeeze(-1);
  aa.select(1, 0).select(1, 1).copy_(torch::zeros_like(yaw));
  auto root = torch::matmul(yaw_matrix(yaw), axis_angle_to_matrix(aa.select(1, 0) * 0.3));
  auto rotations = axis_angle_to_matrix(aa);
  rotations.select(1, 0).copy_(root);
  auto trans = torch::stack({1.5 * torch::sin(0.4 * t.squeeze(-1)),
                             0.9 + 0.03 * torch::sin(3 * t.squeeze(-1)), 0.8 * t.squeeze(-1)},
                            -1);
  return {trans, rotations};
}

class FeaturesTest : public ::testing::Test {
 protected:
  void SetUp() override { torch::manual_seed(3); }
  std::shared_ptr<const body::BodyModel> body_ = body::BodyModel::default_body();
};

TEST_F(FeaturesTest, HasThe508Layout) {
  const body::TorchBody tb(*body_);
  const auto motion = smooth_motion(20, torch::kFloat32);
  const auto enc = encode(tb, motion);
  EXPECT_EQ(enc.features.sizes(), (std::vector<int64_t>{20, kFeatureDim}));
  // Frame 0: zero velocity, identity heading (the canonical frame faces +z).
  EXPECT_LT(enc.features[0].narrow(0, kRootVelocity, 3).abs().max().item<float>(), 1e-7f);
  const auto eye6 = torch::tensor({1.f, 0.f, 0.f, 0.f, 1.f, 0.f});
  EXPECT_LT((enc.features[0].narrow(0, kHeading, 6) - eye6).abs().max().item<float>(), 1e-6f);
  // Canonical frame: the first pelvis sits above the origin.
  const auto pelvis0 = enc.features[0].narrow(0, kJointPositions, 3);
  EXPECT_LT(std::abs(pelvis0[0].item<float>()), 1e-5f);
  EXPECT_LT(std::abs(pelvis0[2].item<float>()), 1e-5f);
  EXPECT_GT(pelvis0[1].item<float>(), 0.5f);
}

TEST_F(FeaturesTest, RoundTripOfLongSmoothMotionIsBelowOneMillimetre) {
  for (const auto dtype : {torch::kFloat64, torch::kFloat32}) {
    const body::TorchBody tb(*body_, dtype);
    const auto motion = smooth_motion(600, dtype);
    const auto enc = encode(tb, motion);
    const auto dec = decode(tb, enc.features, enc.canonicalization);
    const auto original = body::forward_kinematics(tb, motion.local_rotations, motion.translation);
    const double error = (dec.fk.positions - original.positions).norm(2, -1).max().item<double>();
    EXPECT_LT(error, 1e-3) << "dtype " << dtype;
    EXPECT_LT((dec.motion.translation - motion.translation).abs().max().item<double>(), 1e-3);
  }
}

TEST_F(FeaturesTest, AnErrorInOneFramesRootStaysOnThatFrame) {
  // The root is stated per frame, not integrated: moving one frame's pelvis entry or turning its
  // heading moves that frame's keypoints and no other frame's.
  const body::TorchBody tb(*body_);
  const auto enc = encode(tb, smooth_motion(30, torch::kFloat32));
  const auto a = decode_canonical(tb, enc.features).fk.positions;
  at::Tensor off = enc.features.clone();
  off[10][kJointPositions] += 0.4;
  off[10][kJointPositions + 1] += 0.1;
  off[12].narrow(0, kHeading, 6).copy_(matrix_to_rotation_6d(yaw_matrix(torch::tensor(0.5f))));
  const auto b = decode_canonical(tb, off).fk.positions;
  const at::Tensor moved = (b - a).norm(2, -1).amax(-1);  // (T,) largest keypoint move per frame
  for (int64_t f = 0; f < 30; ++f) {
    if (f == 10 || f == 12) {
      EXPECT_GT(moved[f].item<float>(), 0.09f) << "frame " << f;
    } else {
      EXPECT_LT(moved[f].item<float>(), 1e-6f) << "frame " << f;
    }
  }
  // The pelvis moves by exactly the entry's change.
  EXPECT_NEAR((b - a)[10][0][0].item<float>(), 0.4f, 1e-5f);
  EXPECT_NEAR((b - a)[10][0][1].item<float>(), 0.1f, 1e-5f);
}

TEST_F(FeaturesTest, FeaturesIgnoreWhereAndWhichWayTheWindowStarts) {
  const body::TorchBody tb(*body_, torch::kFloat64);
  const auto motion = smooth_motion(60, torch::kFloat64);
  WorldMotion moved = motion;
  const auto turn = yaw_matrix(torch::tensor(1.1, torch::kFloat64));
  moved.local_rotations = motion.local_rotations.clone();
  moved.local_rotations.select(1, 0).copy_(
      torch::matmul(turn, motion.local_rotations.select(1, 0)));
  // Rotate the pelvis trajectory about the vertical through the origin and shift it.
  const auto j0 = tb.rest_offsets()[0];
  moved.translation = torch::matmul(turn, (motion.translation + j0).unsqueeze(-1)).squeeze(-1) -
                      j0 + torch::tensor({3.0, 0.0, -2.0}, torch::kFloat64);
  const auto a = encode(tb, motion).features;
  const auto b = encode(tb, moved).features;
  EXPECT_LT((a - b).abs().max().item<double>(), 1e-9);
}

TEST_F(FeaturesTest, BatchedEncodeMatchesPerSequence) {
  const body::TorchBody tb(*body_);
  const auto m1 = smooth_motion(30, torch::kFloat32), m2 = smooth_motion(30, torch::kFloat32);
  const WorldMotion both{torch::stack({m1.translation, m2.translation}),
                         torch::stack({m1.local_rotations, m2.local_rotations})};
  const auto batched = encode(tb, both).features;
  EXPECT_LT((batched[1] - encode(tb, m2).features).abs().max().item<float>(), 1e-5f);
}

TEST_F(FeaturesTest, StandingStillFeetAreInContactAndSwingingFeetAreNot) {
  const body::TorchBody tb(*body_);
  const int64_t frames = 10;
  auto rotations = torch::eye(3).expand({frames, kNumJoints, 3, 3}).clone();
  // Stand on the floor: the lowest foot keypoint at height 0.
  const float lift = body_->pelvis_height_m();
  auto trans = torch::zeros({frames, 3});
  trans.select(1, 1).fill_(lift);
  // Swing the left leg forward a little more every frame.
  for (int64_t f = 0; f < frames; ++f)
    rotations[f][body::kLeftHip].copy_(axis_angle_to_matrix(torch::tensor({-0.08f * f, 0.f, 0.f})));
  const auto features = encode(tb, {trans, rotations}).features;
  const auto contacts = features.narrow(-1, kContacts, 4);
  // Right ankle and right foot planted; left foot swinging.
  EXPECT_EQ(contacts.select(1, 1).min().item<float>(), 1.0f);
  EXPECT_EQ(contacts.select(1, 3).min().item<float>(), 1.0f);
  EXPECT_EQ(contacts.select(1, 2).narrow(0, 2, frames - 2).max().item<float>(), 0.0f);
}

TEST_F(FeaturesTest, ACropIsTheWindowOfItsFramesCanonicalAtItsFirst) {
  const body::TorchBody tb(*body_, torch::kFloat64);
  const WorldMotion motion = smooth_motion(60, torch::kFloat64);
  const at::Tensor windows = encode(tb, motion).features.unsqueeze(0).expand({2, 60, kFeatureDim});
  const at::Tensor crops =
      crop_windows(tb, windows.contiguous(), torch::tensor({0L, 17L}), /*frames=*/30);
  ASSERT_EQ(crops.sizes(), (std::vector<int64_t>{2, 30, kFeatureDim}));
  for (const int64_t offset : {0L, 17L}) {
    const at::Tensor crop = crops[offset == 0 ? 0 : 1];
    const at::Tensor direct = encode(tb, {motion.translation.narrow(0, offset, 30),
                                          motion.local_rotations.narrow(0, offset, 30)})
                                  .features;
    EXPECT_LT((crop - direct).narrow(-1, 0, kContacts).abs().max().item<double>(), 1e-6)
        << "offset " << offset;
    // The contacts are the window's own at those frames.
    EXPECT_TRUE(crop.narrow(-1, kContacts, 4)
                    .equal(windows[0].narrow(0, offset, 30).narrow(-1, kContacts, 4)));
  }
}

TEST_F(FeaturesTest, DecodeIsDifferentiable) {
  const body::TorchBody tb(*body_);
  const auto motion = smooth_motion(16, torch::kFloat32);
  auto features = encode(tb, motion).features.detach().requires_grad_(true);
  const auto dec = decode_canonical(tb, features);
  dec.fk.positions.select(-2, body::kRightWrist).sum().backward();
  ASSERT_TRUE(features.grad().defined());
  EXPECT_TRUE(torch::isfinite(features.grad()).all().item<bool>());
  EXPECT_GT(features.grad().abs().sum().item<float>(), 0.0f);
}

}  // namespace
}  // namespace fusion::motion

#include "motion/metrics.h"

namespace fusion::motion {
namespace {

TEST(MetricsTest, WindowErrorsOfAnOffsetWindow) {
  const at::Tensor truth = at::randn({10, body::kNumKeypoints, 3}, at::kDouble);
  const WindowErrors same = window_errors(truth, truth, {body::kHead}, 30);
  EXPECT_EQ(same.avg_error_cm, 0);
  EXPECT_EQ(same.mpjpe_cm, 0);
  EXPECT_FALSE(same.traj_fail[2]);
  // Every point 7 cm off along x: fails at 5 cm, passes at 10; velocities unchanged.
  at::Tensor shifted = truth.clone();
  shifted.select(-1, 0).add_(0.07);
  const WindowErrors e = window_errors(shifted, truth, {body::kHead, body::kLeftWrist}, 30);
  EXPECT_NEAR(e.avg_error_cm, 7, 1e-9);
  EXPECT_NEAR(e.mpjpe_cm, 7, 1e-9);
  EXPECT_NEAR(e.mpjpe_hands_cm, 0, 1e-9);
  EXPECT_NEAR(e.mpjve_cm_s, 0, 1e-9);
  EXPECT_TRUE(e.traj_fail[2]);
  EXPECT_FALSE(e.traj_fail[1]);
  EXPECT_DOUBLE_EQ(e.loc_fail[2], 1.0);
}

TEST(MetricsTest, SkatingCountsSlidingLowFeetOnly) {
  // 30 frames: the left foot on the floor sliding 3 cm per frame (0.9 m/s), the right foot still.
  at::Tensor p = at::zeros({30, body::kNumKeypoints, 3}, at::kDouble);
  p.select(1, body::kLeftFoot).select(1, 0).copy_(at::arange(30, at::kDouble) * 0.03);
  EXPECT_NEAR(skating_ratio(p, 30), 1.0, 1e-12);
  EXPECT_NEAR(foot_skating_ratio(p), 1.0, 1e-12);
  // Lifted 10 cm: no longer skating.
  p.select(1, body::kLeftFoot).select(1, 1).fill_(0.1);
  EXPECT_EQ(skating_ratio(p, 30), 0);
  EXPECT_EQ(foot_skating_ratio(p), 0);
}

}  // namespace
}  // namespace fusion::motion
