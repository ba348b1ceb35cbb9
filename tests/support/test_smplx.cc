#include "support/test_smplx.h"

#include <random>
#include <vector>

#include "body/body_model.h"
#include "body/skeleton.h"

namespace fusion::testing {

NpzArchive make_test_smplx(const TestSmplxSpec& spec) {
  using namespace body;
  std::mt19937 rng(spec.seed);
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  const int v = kNumJoints + spec.extra_vertices;
  const int s = spec.shape_dirs;
  const auto& rest = default_rest_positions();

  std::vector<double> v_template(static_cast<size_t>(v) * 3);
  for (int i = 0; i < v; ++i) {
    for (int c = 0; c < 3; ++c) {
      const double base =
          i < kNumJoints ? rest[i][c] : rest[i % kNumJoints][c] + 0.05 * normal(rng);
      v_template[static_cast<size_t>(i) * 3 + c] = base;
    }
  }
  std::vector<double> shapedirs(static_cast<size_t>(v) * 3 * s);
  for (auto& x : shapedirs) x = 0.002 * normal(rng);
  std::vector<double> posedirs(static_cast<size_t>(v) * 3 * 486, 0.0);
  for (int i = kNumJoints; i < v; ++i)
    for (int k = 0; k < 3 * 486; ++k)
      posedirs[static_cast<size_t>(i) * 3 * 486 + k] = 0.001 * normal(rng);
  std::vector<double> j_regressor(static_cast<size_t>(kNumJoints) * v, 0.0);
  for (int j = 0; j < kNumJoints; ++j) j_regressor[static_cast<size_t>(j) * v + j] = 1.0;
  std::vector<double> weights(static_cast<size_t>(v) * kNumJoints, 0.0);
  for (int i = 0; i < v; ++i) {
    if (i < kNumJoints) {
      weights[static_cast<size_t>(i) * kNumJoints + i] = 1.0;
      continue;
    }
    // Two joints: the nearest one and its parent.
    const int a = i % kNumJoints, b = std::max(0, keypoint_parents()[a]);
    const double w = 0.5 + 0.5 * uniform(rng);
    weights[static_cast<size_t>(i) * kNumJoints + a] += w;
    weights[static_cast<size_t>(i) * kNumJoints + b] += 1.0 - w;
  }
  // kintree_table as SMPL-X stores it: (2, 55), root parent 2^32 - 1 in a uint32-like int64.
  std::vector<int64_t> kintree(2 * kNumJoints);
  for (int j = 0; j < kNumJoints; ++j) {
    kintree[static_cast<size_t>(j)] = j == 0 ? 4294967295LL : keypoint_parents()[j];
    kintree[static_cast<size_t>(kNumJoints + j)] = j;
  }
  std::vector<int32_t> faces;
  for (int i = kNumJoints; i + 2 < v; i += 3) faces.insert(faces.end(), {i, i + 1, i + 2});

  NpzArchive npz;
  npz.set("v_template", NpyArray::from_double({v, 3}, v_template));
  npz.set("shapedirs", NpyArray::from_double({v, 3, s}, shapedirs));
  npz.set("posedirs", NpyArray::from_double({v, 3, 486}, posedirs));
  npz.set("J_regressor", NpyArray::from_double({kNumJoints, v}, j_regressor));
  npz.set("weights", NpyArray::from_double({v, kNumJoints}, weights));
  npz.set("kintree_table", NpyArray::from_int64({2, kNumJoints}, kintree));
  npz.set("f", NpyArray::from_int32({static_cast<int64_t>(faces.size() / 3), 3}, faces));
  npz.set("gender", NpyArray::from_string("neutral"));
  return npz;
}

}  // namespace fusion::testing
