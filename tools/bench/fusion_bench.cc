// fusion-bench: Google Benchmark timings of the per-frame and training-path kernels.
//
//   build/bin/fusion-bench [--benchmark_repetitions=5 --benchmark_report_aggregates_only=true]
#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include <random>

#include "body/body_model.h"
#include "body/kinematics.h"
#include "body/kinematics_torch.h"
#include "core/rotation_torch.h"
#include "motion/features.h"

namespace {

using namespace fusion;

body::Pose random_pose(unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> normal(0.f, 0.5f);
  body::Pose pose;
  pose.translation = Eigen::Vector3f(normal(rng), 1.f, normal(rng));
  for (auto& aa : pose.axis_angle) aa = Eigen::Vector3f(normal(rng), normal(rng), normal(rng));
  return pose;
}

// One frame, 55 joints + 10 fingertips, from axis-angle: the per-frame path.
void BM_EigenFkOneFrame(benchmark::State& state) {
  const auto body = body::BodyModel::default_body();
  const body::Pose pose = random_pose(1);
  body::FkFrame frame;
  for (auto _ : state) {
    body::forward_kinematics(*body, pose, &frame);
    benchmark::DoNotOptimize(frame.positions[body::kRightPinkyTip].data());
  }
}
BENCHMARK(BM_EigenFkOneFrame);

// 120 frames, forward and backward through LibTorch FK (rotations from axis-angle).
void BM_TorchFkForwardBackward120(benchmark::State& state) {
  torch::manual_seed(1);
  const body::TorchBody tb(*body::BodyModel::default_body());
  const auto aa0 = torch::randn({120, body::kNumJoints, 3}) * 0.5;
  const auto trans = torch::randn({120, 3});
  for (auto _ : state) {
    auto aa = aa0.clone().requires_grad_(true);
    const auto fk = body::forward_kinematics(tb, axis_angle_to_matrix(aa), trans);
    fk.positions.sum().backward();
    benchmark::DoNotOptimize(aa.grad().data_ptr());
  }
}
BENCHMARK(BM_TorchFkForwardBackward120)->Unit(benchmark::kMillisecond);

// Decoding a 120-frame window of features to world keypoints (the DNO loss path), no gradient.
void BM_DecodeWindow120(benchmark::State& state) {
  torch::manual_seed(2);
  const body::TorchBody tb(*body::BodyModel::default_body());
  const auto features = torch::randn({120, motion::kFeatureDim});
  torch::InferenceMode guard;
  for (auto _ : state) {
    const auto dec = motion::decode_canonical(tb, features);
    benchmark::DoNotOptimize(dec.fk.positions.data_ptr());
  }
}
BENCHMARK(BM_DecodeWindow120)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
