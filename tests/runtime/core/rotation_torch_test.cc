#include "core/rotation_torch.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <functional>

#include "core/rotation.h"

namespace fusion {
namespace {

torch::Tensor random_axis_angle(int64_t n, double max_angle = 3.0) {
  auto axis = torch::randn({n, 3}, torch::kFloat64);
  axis = axis / axis.norm(2, -1, true);
  return axis * torch::rand({n, 1}, torch::kFloat64) * max_angle;
}

// Largest difference between autograd's gradient of sum(w * f(x)) and central differences.
double gradient_error(const std::function<torch::Tensor(const torch::Tensor&)>& f,
                      torch::Tensor x) {
  x = x.detach().clone().requires_grad_(true);
  const auto out = f(x);
  const auto weights = torch::randn_like(out);
  (out * weights).sum().backward();
  const auto analytic = x.grad().flatten();
  auto flat = x.detach().flatten();
  const double h = 1e-6;
  double worst = 0;
  for (int64_t i = 0; i < flat.numel(); ++i) {
    auto plus = flat.clone(), minus = flat.clone();
    plus[i] += h;
    minus[i] -= h;
    const double fp = (f(plus.view(x.sizes())) * weights).sum().item<double>();
    const double fm = (f(minus.view(x.sizes())) * weights).sum().item<double>();
    worst = std::max(worst, std::abs((fp - fm) / (2 * h) - analytic[i].item<double>()));
  }
  return worst;
}

class RotationTorchTest : public ::testing::Test {
 protected:
  void SetUp() override { torch::manual_seed(7); }
};

TEST_F(RotationTorchTest, AxisAngleMatrixRoundTripBatched) {
  const auto aa = random_axis_angle(256).view({4, 64, 3});
  const auto r = axis_angle_to_matrix(aa);
  ASSERT_EQ(r.sizes(), (std::vector<int64_t>{4, 64, 3, 3}));
  const auto eye = torch::eye(3, torch::kFloat64);
  EXPECT_LT((r.transpose(-1, -2).matmul(r) - eye).abs().max().item<double>(), 1e-12);
  EXPECT_LT((matrix_to_axis_angle(r) - aa).abs().max().item<double>(), 1e-9);
}

TEST_F(RotationTorchTest, MatchesEigenImplementation) {
  const auto aa = random_axis_angle(50);
  const auto r = axis_angle_to_matrix(aa);
  const auto q = axis_angle_to_quaternion(aa);
  for (int64_t i = 0; i < 50; ++i) {
    const Eigen::Vector3d e(aa[i][0].item<double>(), aa[i][1].item<double>(),
                            aa[i][2].item<double>());
    const Eigen::Matrix3d re = axis_angle_to_matrix(e);
    const Eigen::Vector4d qe = axis_angle_to_quaternion(e);
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) EXPECT_NEAR(r[i][a][b].item<double>(), re(a, b), 1e-12);
    for (int a = 0; a < 4; ++a) EXPECT_NEAR(q[i][a].item<double>(), qe(a), 1e-12);
    EXPECT_NEAR(heading_angle(r[i]).item<double>(), heading_angle(re), 1e-12);
  }
}

TEST_F(RotationTorchTest, QuaternionAndSixDRoundTrips) {
  const auto aa = random_axis_angle(500);
  const auto r = axis_angle_to_matrix(aa);
  const auto q = matrix_to_quaternion(r);
  EXPECT_LT((q.norm(2, -1) - 1).abs().max().item<double>(), 1e-12);
  EXPECT_GE(q.select(-1, 3).min().item<double>(), 0.0);
  EXPECT_LT((quaternion_to_matrix(q) - r).abs().max().item<double>(), 1e-12);
  EXPECT_LT((quaternion_to_axis_angle(q) - aa).abs().max().item<double>(), 1e-9);
  EXPECT_LT((axis_angle_to_quaternion(aa) - q).abs().max().item<double>(), 1e-9);
  EXPECT_LT((rotation_6d_to_matrix(matrix_to_rotation_6d(r)) - r).abs().max().item<double>(),
            1e-12);
}

TEST_F(RotationTorchTest, FloatInputStaysFloat) {
  const auto aa = random_axis_angle(10).to(torch::kFloat32);
  const auto r = axis_angle_to_matrix(aa);
  EXPECT_EQ(r.scalar_type(), torch::kFloat32);
  EXPECT_LT((matrix_to_axis_angle(r) - aa).abs().max().item<float>(), 1e-4f);
}

TEST_F(RotationTorchTest, GradientsMatchFiniteDifferences) {
  const auto aa = random_axis_angle(6);
  EXPECT_LT(gradient_error([](const torch::Tensor& x) { return axis_angle_to_matrix(x); }, aa),
            1e-6);
  EXPECT_LT(gradient_error([](const torch::Tensor& x) { return axis_angle_to_quaternion(x); }, aa),
            1e-6);
  const auto r = axis_angle_to_matrix(aa);
  EXPECT_LT(gradient_error([](const torch::Tensor& x) { return matrix_to_axis_angle(x); }, r),
            1e-5);
  EXPECT_LT(gradient_error([](const torch::Tensor& x) { return matrix_to_quaternion(x); }, r),
            1e-6);
  const auto q = torch::randn({6, 4}, torch::kFloat64);
  EXPECT_LT(gradient_error([](const torch::Tensor& x) { return quaternion_to_matrix(x); }, q),
            1e-6);
  const auto d6 = torch::randn({6, 6}, torch::kFloat64);
  EXPECT_LT(gradient_error([](const torch::Tensor& x) { return rotation_6d_to_matrix(x); }, d6),
            1e-6);
}

TEST_F(RotationTorchTest, GradientIsFiniteAtIdentity) {
  const auto zero = torch::zeros({2, 3}, torch::kFloat64);
  EXPECT_LT(gradient_error([](const torch::Tensor& x) { return axis_angle_to_matrix(x); }, zero),
            1e-6);
  EXPECT_LT(gradient_error(
                [](const torch::Tensor& x) {
                  return quaternion_to_axis_angle(axis_angle_to_quaternion(x));
                },
                zero),
            1e-6);
  auto eye = torch::eye(3, torch::kFloat64).expand({2, 3, 3}).clone().requires_grad_(true);
  matrix_to_axis_angle(eye).sum().backward();
  EXPECT_TRUE(torch::isfinite(eye.grad()).all().item<bool>());
}

}  // namespace
}  // namespace fusion
