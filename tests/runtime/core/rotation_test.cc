#include "core/rotation.h"

#include <gtest/gtest.h>

#include <random>

namespace fusion {
namespace {

Eigen::Vector3d random_axis_angle(std::mt19937& rng, double max_angle) {
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> angle(0.0, max_angle);
  Eigen::Vector3d axis(normal(rng), normal(rng), normal(rng));
  return axis.normalized() * angle(rng);
}

TEST(RotationTest, AxisAngleMatrixRoundTrip) {
  std::mt19937 rng(1);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d aa = random_axis_angle(rng, 3.1);
    const Eigen::Matrix3d r = axis_angle_to_matrix(aa);
    EXPECT_NEAR((r.transpose() * r - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
    EXPECT_NEAR(r.determinant(), 1.0, 1e-12);
    EXPECT_LT((matrix_to_axis_angle(r) - aa).norm(), 1e-9);
  }
}

TEST(RotationTest, AxisAngleMatchesEigenAngleAxis) {
  const Eigen::Vector3d aa(0.3, -0.2, 0.9);
  const Eigen::Matrix3d expected = Eigen::AngleAxisd(aa.norm(), aa.normalized()).toRotationMatrix();
  EXPECT_LT((axis_angle_to_matrix(aa) - expected).norm(), 1e-12);
}

TEST(RotationTest, TinyAnglesStayAccurate) {
  const Eigen::Vector3d aa(1e-8, -2e-8, 3e-9);
  const Eigen::Matrix3d r = axis_angle_to_matrix(aa);
  EXPECT_LT((matrix_to_axis_angle(r) - aa).norm(), 1e-12);
  EXPECT_LT((quaternion_to_axis_angle(axis_angle_to_quaternion(aa)) - aa).norm(), 1e-15);
}

TEST(RotationTest, QuaternionRoundTrips) {
  std::mt19937 rng(2);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d aa = random_axis_angle(rng, 3.1);
    const Eigen::Vector4d q = axis_angle_to_quaternion(aa);
    EXPECT_NEAR(q.norm(), 1.0, 1e-12);
    EXPECT_GE(q(3), 0.0);
    EXPECT_LT((quaternion_to_matrix(q) - axis_angle_to_matrix(aa)).norm(), 1e-12);
    EXPECT_LT((matrix_to_quaternion(axis_angle_to_matrix(aa)) - q).norm(), 1e-9);
    EXPECT_LT((quaternion_to_axis_angle(q) - aa).norm(), 1e-9);
  }
}

TEST(RotationTest, SixDRoundTripAndGramSchmidt) {
  std::mt19937 rng(3);
  for (int i = 0; i < 100; ++i) {
    const Eigen::Matrix3d r = axis_angle_to_matrix(random_axis_angle(rng, 3.1));
    const Vec6<double> d6 = matrix_to_rotation_6d(r);
    EXPECT_LT((d6.head<3>() - r.col(0)).norm(), 1e-15);
    EXPECT_LT((rotation_6d_to_matrix(d6) - r).norm(), 1e-12);
    // A perturbed 6D vector still decodes to a proper rotation.
    Vec6<double> noisy = 1.7 * d6 + 0.1 * Vec6<double>::Random();
    const Eigen::Matrix3d q = rotation_6d_to_matrix(noisy);
    EXPECT_NEAR((q.transpose() * q - Eigen::Matrix3d::Identity()).norm(), 0.0, 1e-12);
    EXPECT_NEAR(q.determinant(), 1.0, 1e-12);
  }
}

TEST(RotationTest, HeadingRecoversYawOfYawPitchRoll) {
  for (double yaw : {-3.0, -1.2, 0.0, 0.4, 2.9}) {
    const Eigen::Matrix3d r = yaw_matrix(yaw) * axis_angle_to_matrix(Eigen::Vector3d(0.3, 0, 0)) *
                              axis_angle_to_matrix(Eigen::Vector3d(0, 0, -0.5));
    EXPECT_NEAR(heading_angle(r), yaw, 1e-12);
  }
  // +90 degrees of yaw turns +Z (forward) into +X.
  EXPECT_LT((yaw_matrix(M_PI / 2) * Eigen::Vector3d::UnitZ() - Eigen::Vector3d::UnitX()).norm(),
            1e-12);
}

}  // namespace
}  // namespace fusion
