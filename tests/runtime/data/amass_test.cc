#include "data/amass.h"

#include <gtest/gtest.h>

#include <random>
#include <span>

#include "core/npz.h"
#include "core/rotation.h"
#include "support/temp_dir.h"

namespace fusion::data {
namespace {

using namespace body;
using Eigen::Matrix3f;
using Eigen::Vector3f;

// An AMASS-style file as that ecosystem writes it: Z up, float64.
void write_file(const std::string& path, int frames, int width, const char* rate_name,
                const std::vector<double>& poses, const std::vector<double>& trans) {
  NpzArchive npz;
  npz.set("poses", NpyArray::from_double({frames, width}, poses));
  npz.set("trans", NpyArray::from_double({frames, 3}, trans));
  const std::vector<double> betas(10, 0.1);
  npz.set("betas", NpyArray::from_double({10}, betas));
  const double rate = 60;
  if (rate_name) npz.set(rate_name, NpyArray::from_double({}, std::span<const double>(&rate, 1)));
  npz.set("gender", NpyArray::from_string("female"));
  ASSERT_TRUE(npz.write(path).ok());
}

TEST(AmassTest, ZUpBecomesYUp) {
  testing::ScopedTempDir dir;
  const std::string path = dir.file("zup.npz");
  std::vector<double> poses(2 * 165, 0.0), trans = {1, 2, 3, 1, 2, 3};
  poses[3 * kLeftKnee] = 0.5;  // a local rotation: untouched by the change of axes
  write_file(path, 2, 165, "mocap_frame_rate", poses, trans);
  AmassOptions options;
  options.fps = 0;
  const auto s = read_amass(path, options);
  ASSERT_TRUE(s.ok()) << s.status().to_string();
  EXPECT_EQ(s->num_frames(), 2);
  EXPECT_DOUBLE_EQ(s->fps, 60);
  EXPECT_EQ(s->betas.size(), 10u);
  EXPECT_EQ(s->name, "zup");
  // (x, y, z) Z-up -> (x, z, -y) Y-up.
  EXPECT_LT((s->frames[0].translation - Vector3f(1, 3, -2)).norm(), 1e-6f);
  const Matrix3f root = axis_angle_to_matrix<float>(s->frames[0].axis_angle[0]);
  EXPECT_LT((root * Vector3f::UnitZ() - Vector3f::UnitY()).norm(), 1e-6f);  // Z-up's up is up
  EXPECT_LT((s->frames[0].axis_angle[kLeftKnee] - Vector3f(0.5f, 0, 0)).norm(), 1e-6f);
  EXPECT_FALSE(s->has_hands);
}

TEST(AmassTest, SmplhPosesAndTheOtherRateNameAreRead) {
  testing::ScopedTempDir dir;
  const std::string path = dir.file("smplh.npz");
  std::vector<double> poses(156, 0.0), trans(3, 0.0);
  poses[3 * 22] = 0.25;  // SMPL+H joint 22: the left hand's index1
  write_file(path, 1, 156, "mocap_framerate", poses, trans);
  const auto s = read_amass(path, {Vector3f::Zero(), 0});
  ASSERT_TRUE(s.ok()) << s.status().to_string();
  EXPECT_LT((s->frames[0].axis_angle[kLeftIndex1] - Vector3f(0.25f, 0, 0)).norm(), 1e-6f);
  EXPECT_EQ(s->frames[0].axis_angle[kJaw], Vector3f::Zero());
  EXPECT_TRUE(s->has_hands);
}

TEST(AmassTest, WriteThenReadIsTheSameSequence) {
  testing::ScopedTempDir dir;
  std::mt19937_64 rng(3);
  std::normal_distribution<float> n(0.0f, 0.4f);
  Sequence s;
  s.fps = 30;
  for (int f = 0; f < 4; ++f) {
    Pose p = Pose::rest();
    p.translation = Vector3f(n(rng), 1 + n(rng), n(rng));
    for (auto& aa : p.axis_angle) aa = Vector3f(n(rng), n(rng), n(rng));
    s.frames.push_back(p);
  }
  AmassOptions options;
  options.pelvis_rest_m = Vector3f(0.003f, -0.35f, 0.01f);  // as a real SMPL-X model's would be
  ASSERT_TRUE(write_amass(s, dir.file("out.npz"), options).ok());
  // What the ecosystem expects to find.
  const auto npz = NpzArchive::read(dir.file("out.npz"));
  ASSERT_TRUE(npz.ok());
  const int64_t poses_shape[] = {4, 165};
  EXPECT_TRUE(npz->get("poses", poses_shape, "(N, 165)").ok());
  EXPECT_TRUE(npz->contains("mocap_frame_rate"));
  EXPECT_EQ(*(*npz->get("gender"))->to_string(), "neutral");
  const auto back = read_amass(dir.file("out.npz"), options);
  ASSERT_TRUE(back.ok()) << back.status().to_string();
  for (int f = 0; f < 4; ++f) {
    EXPECT_LT((back->frames[f].translation - s.frames[f].translation).norm(), 1e-5f);
    for (int j = 0; j < kNumJoints; ++j) {
      const Matrix3f a = axis_angle_to_matrix<float>(back->frames[f].axis_angle[j]);
      const Matrix3f b = axis_angle_to_matrix<float>(s.frames[f].axis_angle[j]);
      EXPECT_LT((a - b).norm(), 1e-5f);
    }
  }
}

TEST(AmassTest, BadFilesNameTheField) {
  testing::ScopedTempDir dir;
  struct Case {
    std::string name;
    int width;
    const char* rate;
    const char* expected;
  };
  const std::vector<Case> cases = {
      {"width.npz", 99, "mocap_frame_rate", "array 'poses' has shape (2, 99), expected (N, 165)"},
      {"rate.npz", 165, nullptr, "no 'mocap_frame_rate' (or 'mocap_framerate')"},
  };
  for (const auto& c : cases) {
    const std::string path = dir.file(c.name);
    write_file(path, 2, c.width, c.rate, std::vector<double>(2 * c.width, 0.0),
               std::vector<double>(6, 0.0));
    const auto s = read_amass(path);
    ASSERT_FALSE(s.ok());
    EXPECT_NE(s.status().message().find(path), std::string::npos) << s.status().message();
    EXPECT_NE(s.status().message().find(c.expected), std::string::npos) << s.status().message();
  }
  // Missing arrays and a trans of the wrong length.
  NpzArchive npz;
  npz.set("trans", NpyArray::from_double({1, 3}, std::vector<double>(3, 0.0)));
  ASSERT_TRUE(npz.write(dir.file("noposes.npz")).ok());
  const auto no_poses = read_amass(dir.file("noposes.npz"));
  ASSERT_FALSE(no_poses.ok());
  EXPECT_NE(no_poses.status().message().find("'poses'"), std::string::npos)
      << no_poses.status().message();
  NpzArchive untranslated;
  untranslated.set("poses", NpyArray::from_double({2, 165}, std::vector<double>(330, 0.0)));
  const double rate = 30;
  untranslated.set("mocap_frame_rate",
                   NpyArray::from_double({}, std::span<const double>(&rate, 1)));
  ASSERT_TRUE(untranslated.write(dir.file("notrans.npz")).ok());
  const auto no_trans = read_amass(dir.file("notrans.npz"));
  ASSERT_FALSE(no_trans.ok());
  EXPECT_NE(no_trans.status().message().find("notrans.npz"), std::string::npos);
  EXPECT_NE(no_trans.status().message().find("'trans'"), std::string::npos)
      << no_trans.status().message();
  npz.set("poses", NpyArray::from_double({2, 165}, std::vector<double>(330, 0.0)));
  ASSERT_TRUE(npz.write(dir.file("short.npz")).ok());
  const auto short_trans = read_amass(dir.file("short.npz"));
  ASSERT_FALSE(short_trans.ok());
  EXPECT_NE(short_trans.status().message().find("'trans'"), std::string::npos)
      << short_trans.status().message();
}

}  // namespace
}  // namespace fusion::data
