#include "motion/normalization.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>

#include "core/npz.h"
#include "motion/features.h"
#include "support/temp_dir.h"

namespace fusion::motion {
namespace {

namespace fs = std::filesystem;

class NormalizationTest : public ::testing::Test {
 protected:
  void SetUp() override {
    torch::manual_seed(9);
    path_ = dir_.file("normalizer.npz");
  }
  fusion::testing::ScopedTempDir dir_;
  std::string path_;
};

TEST_F(NormalizationTest, FitGivesZeroMeanUnitStd) {
  const auto data = torch::randn({4, 250, 8}) * torch::arange(1, 9) + torch::arange(8);
  NormalizerFit fit(8);
  fit.add(data.narrow(0, 0, 2));
  fit.add(data.narrow(0, 2, 2));
  EXPECT_EQ(fit.count(), 1000);
  const auto norm = fit.finish().value();
  const auto x = norm.normalize(data).reshape({-1, 8});
  EXPECT_LT(x.mean(0).abs().max().item<float>(), 1e-4f);
  EXPECT_LT((x.std(0, false) - 1).abs().max().item<float>(), 1e-3f);
  EXPECT_LT((norm.denormalize(norm.normalize(data)) - data).abs().max().item<float>(), 1e-4f);
}

TEST_F(NormalizationTest, ConstantDimensionsStayFinite) {
  NormalizerFit fit(3);
  fit.add(torch::ones({10, 3}));
  const auto norm = fit.finish().value();
  EXPECT_TRUE(torch::isfinite(norm.normalize(torch::ones({2, 3}) * 2)).all().item<bool>());
  EXPECT_GE(norm.std().min().item<float>(), static_cast<float>(Normalizer::kMinStd));
}

TEST_F(NormalizationTest, PlausiblePosesOutsideTheTrainingSpreadEncodeModestly) {
  // Training motion whose collar rotation (joint 13's 6D block) never moves and whose other
  // dimensions vary a little: another person's collar, 0.1 off (about 6 degrees), and a
  // pelvis-relative joint 3 cm off must stay within a few units, not reach thousands.
  const at::Tensor data = torch::randn({500, kFeatureDim}) * 1e-3 + 0.5;
  const int collar = kLocalRotations + 6 * 12;  // joint 13 is the 13th of joints 1..54
  data.slice(1, collar, collar + 6).fill_(0.5);
  NormalizerFit fit(kFeatureDim);
  fit.add(data);
  const Normalizer norm = fit.finish().value();
  EXPECT_TRUE(torch::equal(norm.std(), feature_std_floor()));
  at::Tensor other = data[0].clone();
  other.slice(0, collar, collar + 6) += 0.1;
  other[kJointPositions + 30] += 0.03;
  const at::Tensor encoded = norm.normalize(other);
  EXPECT_LT(encoded.abs().max().item<float>(), 3.0f);
  EXPECT_GT(encoded.slice(0, collar, collar + 6).abs().min().item<float>(), 1.0f);
}

TEST_F(NormalizationTest, SaveLoadRoundTrip) {
  const Normalizer norm(torch::randn({508}), torch::rand({508}) + 0.1);
  ASSERT_TRUE(norm.save(path_).ok());
  const auto loaded = Normalizer::load(path_, 508);
  ASSERT_TRUE(loaded.ok()) << loaded.status().to_string();
  EXPECT_TRUE(torch::equal(loaded->mean(), norm.mean()));
  EXPECT_TRUE(torch::equal(loaded->std(), norm.std()));
}

TEST_F(NormalizationTest, LoadRejectsWrongDimensionAndBadStd) {
  ASSERT_TRUE(Normalizer(torch::zeros({10}), torch::ones({10})).save(path_).ok());
  const auto wrong = Normalizer::load(path_, 508);
  ASSERT_FALSE(wrong.ok());
  EXPECT_NE(wrong.status().message().find("array 'mean' has shape (10,), expected (508,)"),
            std::string::npos)
      << wrong.status().message();

  NpzArchive npz;
  const std::vector<float> mean = {0, 0}, std = {1, -1};
  npz.set("mean", NpyArray::from_float({2}, mean));
  npz.set("std", NpyArray::from_float({2}, std));
  ASSERT_TRUE(npz.write(path_).ok());
  const auto bad = Normalizer::load(path_);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("dimension 1"), std::string::npos);
}

TEST_F(NormalizationTest, EmptyFitFails) { EXPECT_FALSE(NormalizerFit(4).finish().ok()); }

}  // namespace
}  // namespace fusion::motion
