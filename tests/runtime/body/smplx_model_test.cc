#include "body/smplx_model.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>

#include "body/body_model.h"
#include "body/kinematics_torch.h"
#include "core/rotation_torch.h"
#include "support/temp_dir.h"
#include "support/test_smplx.h"

namespace fusion::body {
namespace {

namespace fs = std::filesystem;

class SmplxModelTest : public ::testing::Test {
 protected:
  void SetUp() override {
    torch::manual_seed(5);
    path_ = dir_.file("SMPLX_TEST.npz");
    ASSERT_TRUE(fusion::testing::make_test_smplx().write(path_).ok());
  }

  // Rewrites the model with one array replaced.
  void replace(const std::string& name, NpyArray array) {
    auto npz = fusion::testing::make_test_smplx();
    npz.set(name, std::move(array));
    ASSERT_TRUE(npz.write(path_).ok());
  }

  fusion::testing::ScopedTempDir dir_;
  std::string path_;
};

TEST_F(SmplxModelTest, LoadsTestModel) {
  const auto model = SmplxModel::load(path_);
  ASSERT_TRUE(model.ok()) << model.status().to_string();
  EXPECT_EQ(model->num_vertices(), kNumJoints + 40);
  EXPECT_EQ(model->num_shape_dirs(), 20);
  EXPECT_EQ(model->posedirs.sizes(), (std::vector<int64_t>{kNumJoints + 40, 3, 486}));
  EXPECT_EQ(model->faces.scalar_type(), torch::kLong);
}

TEST_F(SmplxModelTest, TruncatedFileNamesTheFile) {
  fs::resize_file(path_, fs::file_size(path_) - 100);
  const auto model = SmplxModel::load(path_);
  ASSERT_FALSE(model.ok());
  EXPECT_NE(model.status().message().find("SMPLX_TEST.npz"), std::string::npos);
}

TEST_F(SmplxModelTest, WrongArrayShapeNamesTheArray) {
  replace("weights", NpyArray::from_double({kNumJoints + 40, 54},
                                           std::vector<double>((kNumJoints + 40) * 54, 0.0)));
  const auto model = SmplxModel::load(path_);
  ASSERT_FALSE(model.ok());
  EXPECT_NE(model.status().message().find("array 'weights' has shape (95, 54), expected (V, 55)"),
            std::string::npos)
      << model.status().message();
}

TEST_F(SmplxModelTest, MissingArrayIsNamed) {
  auto npz = fusion::testing::make_test_smplx();
  npz.erase("J_regressor");
  ASSERT_TRUE(npz.write(path_).ok());
  const auto model = SmplxModel::load(path_);
  ASSERT_FALSE(model.ok());
  EXPECT_NE(model.status().message().find("'J_regressor' is missing"), std::string::npos);
}

TEST_F(SmplxModelTest, OutOfRangeFaceIsRejected) {
  replace("f", NpyArray::from_int32({1, 3}, std::vector<int32_t>{0, 1, 100000}));
  const auto model = SmplxModel::load(path_);
  ASSERT_FALSE(model.ok());
  EXPECT_NE(model.status().message().find("array 'f' names vertex 100000"), std::string::npos);
}

TEST_F(SmplxModelTest, SkinnedJointVerticesFollowTheirJoints) {
  const auto model = SmplxModel::load(path_).value();
  const auto betas = torch::randn({10});
  const auto rotations = axis_angle_to_matrix(torch::randn({4, kNumJoints, 3}) * 0.6);
  const auto translation = torch::randn({4, 3});
  const auto mesh = skin(model, betas, rotations, translation);
  ASSERT_EQ(mesh.vertices.sizes(), (std::vector<int64_t>{4, kNumJoints + 40, 3}));
  // The test model puts vertex j on joint j, skinned to it alone: the regressor applied to the
  // posed mesh gives back the skeleton's joints.
  const auto regressed = torch::matmul(model.j_regressor, mesh.vertices);
  EXPECT_LT((regressed - mesh.joints).abs().max().item<float>(), 1e-5f);
  // The rest pose at the origin reproduces the shaped template.
  const auto rest = skin(model, betas, torch::eye(3).expand({kNumJoints, 3, 3}), torch::zeros({3}));
  EXPECT_LT((rest.vertices - shaped_vertices(model, betas)).abs().max().item<float>(), 1e-5f);
}

TEST_F(SmplxModelTest, BodyFromSmplxRegressesJointsAndSnapsSites) {
  auto model = std::make_shared<const SmplxModel>(SmplxModel::load(path_).value());
  const std::array<int, kNumFingertips> tips = {60, 61, 62, 63, 64, 65, 66, 67, 68, 69};
  const std::vector<float> betas = {0.5f, -0.3f};
  const auto body = BodyModel::from_smplx(model, betas, tips);
  ASSERT_TRUE(body.ok()) << body.status().to_string();
  const auto shaped = shaped_vertices(*model, torch::tensor(betas));
  for (int j = 0; j < kNumJoints; ++j)
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR((*body)->rest_positions()[j][c], shaped[j][c].item<float>(), 1e-5f);
  for (const auto& site : (*body)->contact_sites()) {
    ASSERT_GE(site.vertex, 0);
    ASSERT_LT(site.vertex, model->num_vertices());
    const auto v = shaped[site.vertex];
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR((*body)->rest_positions()[site.joint][c] + site.offset[c], v[c].item<float>(),
                  1e-5f);
  }
  // The default fingertip ids do not exist on this small mesh.
  const auto bad = BodyModel::from_smplx(model, betas);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("left_thumb_tip vertex 5361"), std::string::npos);
}

}  // namespace
}  // namespace fusion::body
