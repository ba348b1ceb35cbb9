// fusion-bench: Google Benchmark timings of the per-frame and training-path kernels.
//
//   build/bin/fusion-bench [--benchmark_repetitions=5 --benchmark_report_aggregates_only=true]
#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include <chrono>
#include <random>

#include "body/body_model.h"
#include "body/kinematics.h"
#include "body/kinematics_torch.h"
#include "core/rotation_torch.h"
#include "core/strings.h"
#include "diffusion/config.h"
#include "diffusion/ddim.h"
#include "diffusion/denoiser.h"
#include "diffusion/trainer.h"
#include "dno/objectives.h"
#include "dno/optimizer.h"
#include "motion/features.h"
#include "stream/solver.h"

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

// A prior of `config`'s shape with random weights and unit statistics, frozen: what the timings
// need (a pass costs the same whatever the weights).
diffusion::Prior random_prior(const diffusion::DenoiserConfig& config) {
  diffusion::Prior prior;
  prior.denoiser = std::make_unique<diffusion::Denoiser>(config);
  prior.mean = torch::zeros({config.feature_dim});
  prior.std = torch::ones({config.feature_dim});
  prior.freeze();
  return prior;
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

// The machine's own single-precision matrix-multiply peak, measured once per run (the best of 20
// 1024 x 1024 x 1024 products after ten to warm up), in GFLOP/s: the yardstick for the denoiser's
// figures.
double matmul_peak_gflops() {
  static const double peak = [] {
    const auto a = torch::randn({1024, 1024}), b = torch::randn({1024, 1024});
    for (int i = 0; i < 10; ++i) benchmark::DoNotOptimize(torch::mm(a, b).data_ptr());  // warm up
    double best = 0;
    for (int i = 0; i < 20; ++i) {
      const auto t0 = std::chrono::steady_clock::now();
      const auto c = torch::mm(a, b);
      benchmark::DoNotOptimize(c.data_ptr());
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      best = std::max(best, 2.0 * 1024 * 1024 * 1024 / s / 1e9);
    }
    return best;
  }();
  return peak;
}

void BM_MatmulPeak1024(benchmark::State& state) {
  const auto a = torch::randn({1024, 1024}), b = torch::randn({1024, 1024});
  for (auto _ : state) benchmark::DoNotOptimize(torch::mm(a, b).data_ptr());
  state.counters["GFLOP"] = benchmark::Counter(2.0 * 1024 * 1024 * 1024 / 1e9,
                                               benchmark::Counter::kIsIterationInvariantRate);
  state.counters["peak_GFLOP/s"] = matmul_peak_gflops();
}
BENCHMARK(BM_MatmulPeak1024)->Unit(benchmark::kMillisecond);

// The denoiser sizes the benchmarks take (range): 0, the streaming size; 1, the paper's; 2, the
// streaming size two layers deeper (the deeper branch: fusion-train --grow-layers 2).
diffusion::DenoiserConfig bench_size(int64_t i) {
  diffusion::DenoiserConfig c = *diffusion::denoiser_config(i == 1 ? "paper" : "stream");
  if (i == 2) {
    c.layers += 2;
    c.name += " +2 layers";
  }
  return c;
}

// Multiply-adds of one denoiser forward pass at N frames, batch 1, counted as 2 FLOPs each.
double denoiser_flops(const diffusion::DenoiserConfig& c, int n) {
  const double l = n + 1, w = c.width, f = c.feedforward, d = c.feature_dim;
  const double layer = 2 * l * w * 3 * w + 2 * 2 * l * l * w + 2 * l * w * w + 2 * 2 * l * w * f;
  return c.layers * layer + 2 * n * d * w * 2 + 2 * 2 * w * w;
}

// Rate counters: GFLOP per second of the loop, the measured peak, and their ratio.
class RateCounter {
 public:
  explicit RateCounter(benchmark::State& state)
      : state_(state), t0_(std::chrono::steady_clock::now()) {}
  void finish(double flops_per_iteration) {
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
    const double rate = flops_per_iteration * static_cast<double>(state_.iterations()) / s / 1e9;
    state_.counters["GFLOP/s"] = rate;
    state_.counters["of_peak"] = rate / matmul_peak_gflops();
  }

 private:
  benchmark::State& state_;
  std::chrono::steady_clock::time_point t0_;
};

// The denoiser at N = 120, batch 1: forward (evaluation mode, no gradient).
void BM_DenoiserForward(benchmark::State& state) {
  const auto config = bench_size(state.range(0));
  torch::manual_seed(3);
  const diffusion::Denoiser model(config);
  state.SetLabel(config.name + " " + std::to_string(model.parameter_count()) + " parameters");
  const auto x = torch::randn({1, 120, config.feature_dim});
  const auto t = torch::full({1}, 100, torch::kLong);
  torch::NoGradGuard no_grad;
  matmul_peak_gflops();
  RateCounter rate(state);
  for (auto _ : state) benchmark::DoNotOptimize(model.forward(x, t).data_ptr());
  rate.finish(denoiser_flops(config, 120));
}
BENCHMARK(BM_DenoiserForward)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

// Forward and backward to the input (the DNO path: parameters frozen, gradient to x).
void BM_DenoiserForwardBackward(benchmark::State& state) {
  const auto config = bench_size(state.range(0));
  torch::manual_seed(4);
  diffusion::Denoiser model(config);
  state.SetLabel(config.name + " " + std::to_string(model.parameter_count()) + " parameters");
  for (auto& p : model.parameters()) p.requires_grad_(false);
  const auto x0 = torch::randn({1, 120, config.feature_dim});
  const auto t = torch::full({1}, 100, torch::kLong);
  matmul_peak_gflops();
  RateCounter rate(state);
  for (auto _ : state) {
    auto x = x0.clone().requires_grad_(true);
    model.forward(x, t).sum().backward();
    benchmark::DoNotOptimize(x.grad().data_ptr());
  }
  rate.finish(3 * denoiser_flops(config, 120));  // backward to the input: about twice forward
}
BENCHMARK(BM_DenoiserForwardBackward)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

// One training step of the streaming size (batch 32, N = 120, the reconstruction term alone,
// AdamW and the weight average): FP32 (0) against bf16 autocast (1).
void BM_TrainStep(benchmark::State& state) {
  const auto config = *diffusion::denoiser_config("stream");
  torch::manual_seed(8);
  diffusion::TrainOptions options;
  options.bf16 = state.range(0) == 1;
  diffusion::Trainer trainer(config, options, torch::zeros({config.feature_dim}),
                             torch::ones({config.feature_dim}));
  state.SetLabel(options.bf16 ? "bf16 autocast" : "fp32");
  const auto batch = torch::randn({32, 120, config.feature_dim});
  trainer.step(batch);
  for (auto _ : state) benchmark::DoNotOptimize(trainer.step(batch).total);
}
BENCHMARK(BM_TrainStep)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->MinTime(5);

// A K-step DDIM chain of the streaming size from x_T to x0 and the gradient back to x_T.
void BM_DdimChainWithGradient(benchmark::State& state) {
  const auto config = *diffusion::denoiser_config("stream");
  const int k = static_cast<int>(state.range(0));
  torch::manual_seed(5);
  diffusion::Denoiser model(config);
  for (auto& p : model.parameters()) p.requires_grad_(false);
  const diffusion::NoiseSchedule schedule;
  const auto z0 = torch::randn({1, 120, config.feature_dim});
  matmul_peak_gflops();
  RateCounter rate(state);
  for (auto _ : state) {
    auto z = z0.clone().requires_grad_(true);
    diffusion::ddim_sample(model, schedule, z, {k, false}).sum().backward();
    benchmark::DoNotOptimize(z.grad().data_ptr());
  }
  rate.finish(3 * k * denoiser_flops(config, 120));
}
BENCHMARK(BM_DdimChainWithGradient)->Arg(1)->Arg(2)->Arg(4)->Arg(10)->Unit(benchmark::kMillisecond);

// One DNO iteration of the streaming-size prior at N = 120: K-step DDIM chain, decoding, the VR
// task's close term (head, wrists, fingertips on every frame) and the prior terms, backward to
// z, and the Adam update.
void BM_DnoIteration(benchmark::State& state) {
  const auto config = *diffusion::denoiser_config("stream");
  const int k = static_cast<int>(state.range(0));
  torch::manual_seed(6);
  const diffusion::Prior prior = random_prior(config);
  const body::TorchBody tb(*body::BodyModel::default_body());
  std::vector<dno::Point> points = {{dno::Point::kKeypoint, body::kHead},
                                    {dno::Point::kKeypoint, body::kLeftWrist},
                                    {dno::Point::kKeypoint, body::kRightWrist}};
  for (int f = 0; f < body::kNumFingertips; ++f)
    points.push_back({dno::Point::kKeypoint, body::kNumJoints + f});
  const int64_t n = static_cast<int64_t>(points.size());
  const dno::Task task = {
      dno::close(points, torch::zeros({1, 120, n, 3}), torch::ones({1, 120, n})), dno::likelihood(),
      dno::decorrelation(), dno::foot_skating(), dno::foot_height()};
  auto z = torch::randn({1, 120, config.feature_dim}).requires_grad_(true);
  torch::optim::Adam adam({z}, torch::optim::AdamOptions(1e-2));
  for (auto _ : state) {
    const dno::Evaluation e = dno::evaluate(prior, tb, z, k, false);
    at::Tensor loss = torch::zeros({});
    for (const auto& o : task) loss = loss + o->loss(e);
    adam.zero_grad();
    loss.backward();
    adam.step();
    benchmark::DoNotOptimize(z.data_ptr());
  }
}
BENCHMARK(BM_DnoIteration)->Arg(1)->Arg(2)->Arg(4)->Arg(10)->Unit(benchmark::kMillisecond);

// The parts of one optimiser step of the streaming tick (N = 40, batch 1, the warm start's
// levels at 275), each forward and backward to its input (range): 0, the denoiser's one DDIM step
// from the warm start; 1, the decoding of features to canonical keypoints (rotations, root, FK);
// 2, the tick's terms on a decoded window; 3, all of it with an Adam update (torch's, without the
// tick's gradient normalisation: a few tensor operations); 4, the same with the network's passes
// in bf16 (StreamParams::bf16); 5, part 3 on the network two layers deeper.
void BM_TickStepParts(benchmark::State& state) {
  const int part = static_cast<int>(state.range(0));
  const auto config = bench_size(part == 5 ? 2 : 0);
  static const char* kNames[] = {"denoiser",   "decode",           "terms",
                                 "whole step", "whole step, bf16", "whole step, 2 layers deeper"};
  state.SetLabel(kNames[part]);
  torch::manual_seed(6);
  const diffusion::Prior prior = random_prior(config);
  const body::TorchBody tb(*body::BodyModel::default_body());
  const int64_t n = 40;
  std::vector<dno::Point> points = {{dno::Point::kKeypoint, body::kHead},
                                    {dno::Point::kKeypoint, body::kLeftWrist},
                                    {dno::Point::kKeypoint, body::kRightWrist}};
  const dno::Task task = {
      dno::likelihood(),
      dno::decorrelation(),
      dno::foot_skating(),
      dno::foot_height(),
      dno::close(points, torch::zeros({1, n, 3, 3}), torch::ones({1, n, 3})),
      dno::orientation({body::kHead, body::kLeftWrist, body::kRightWrist},
                       torch::eye(3).expand({1, n, 3, 3, 3}).contiguous(), torch::ones({1, n, 3}))};
  // A plausible window to decode: the rest pose's features, encoded.
  const at::Tensor rest_features = [&] {
    torch::NoGradGuard guard;
    const at::Tensor rotations = torch::eye(3).expand({1, n, body::kNumJoints, 3, 3}).contiguous();
    const at::Tensor translation = torch::zeros({1, n, 3}) + torch::tensor({0.f, 0.9f, 0.f});
    return motion::encode(tb, {translation, rotations}).features;
  }();
  const dno::WarmStart warm{torch::zeros({1, n, config.feature_dim}), torch::full({1, n}, 275L)};
  motion::Decoded rest_decoded;
  {
    torch::NoGradGuard guard;
    rest_decoded = motion::decode_canonical(tb, rest_features);
  }
  auto z = torch::randn({1, n, config.feature_dim}).requires_grad_(true);
  torch::optim::Adam adam({z}, torch::optim::AdamOptions(1e-2));
  for (auto _ : state) {
    if (part == 0) {
      static const diffusion::NoiseSchedule schedule;
      const at::Tensor x_t = schedule.add_noise(warm.x0, z, warm.levels);
      diffusion::ddim_sample_levels(*prior.denoiser, schedule, x_t, warm.levels, 1)
          .sum()
          .backward();
    } else if (part == 1) {
      auto f = rest_features.clone().requires_grad_(true);
      const motion::Decoded d = motion::decode_canonical(tb, f);
      (d.fk.positions.sum() + d.fk.rotations.sum()).backward();
    } else if (part == 2) {
      auto f = rest_features.clone().requires_grad_(true);
      dno::Evaluation e;
      e.z = z;
      e.decoded = rest_decoded;
      e.decoded.fk.positions = rest_decoded.fk.positions.clone().requires_grad_(true);
      e.decoded.fk.rotations = rest_decoded.fk.rotations.clone().requires_grad_(true);
      e.features = f;
      at::Tensor loss = torch::zeros({});
      for (const auto& o : task) loss = loss + o->loss(e);
      loss.backward();
    } else {
      const dno::Evaluation e = dno::evaluate(prior, tb, z, 1, false, -1, &warm, part == 4);
      at::Tensor loss = torch::zeros({});
      for (const auto& o : task) loss = loss + o->loss(e);
      adam.zero_grad();
      loss.backward();
      adam.step();
    }
    benchmark::DoNotOptimize(z.data_ptr());
  }
}
BENCHMARK(BM_TickStepParts)->DenseRange(0, 5)->Unit(benchmark::kMillisecond);

// The streaming solver with a stream-size prior (random weights: the cost does not depend on
// them). A model that answers rest-pose tracker frames at 90 Hz.
struct StreamBench {
  std::unique_ptr<stream::StreamModel> model;
  std::vector<std::unique_ptr<stream::Session>> sessions;
  body::FkFrame rest;
  int64_t t_us = 0;

  explicit StreamBench(int count, stream::StreamParams params = {}) {
    const auto config = *diffusion::denoiser_config("stream");
    torch::manual_seed(7);
    model = std::make_unique<stream::StreamModel>(random_prior(config),
                                                  body::BodyModel::default_body(), params);
    body::forward_kinematics(model->body(), body::Pose::rest(), &rest);
    for (int i = 0; i < count; ++i)
      sessions.push_back(std::make_unique<stream::Session>(*model, 0, i + 1));
  }
  stream::BodyFrame observe(stream::Session& s) {
    constexpr uint32_t kParts = stream::kPartHead | stream::kPartLeftWrist |
                                stream::kPartRightWrist | stream::kPartLeftFingertips |
                                stream::kPartRightFingertips;
    return s.observe(stream::tracker_input(model->body(), rest, kParts, t_us), t_us);
  }
  void advance(int64_t us) {  // every session gets frames at 90 Hz for `us`
    for (int64_t end = t_us + us; t_us < end; t_us += 11'111)
      for (auto& s : sessions) observe(*s);
  }
};

// Ticks of every session of `b`, one optimiser step each, with the frames of one hop (100 ms at
// 90 Hz) observed before each (not timed), after 4 s of frames and a first tick.
void time_ticks(benchmark::State& state, StreamBench& b, int steps = 1) {
  std::vector<stream::Session*> batch;
  for (auto& s : b.sessions) batch.push_back(s.get());
  b.advance(4'000'000);
  stream::tick(*b.model, batch, steps, b.t_us);
  for (auto _ : state) {
    state.PauseTiming();
    b.advance(100'000);
    state.ResumeTiming();
    benchmark::DoNotOptimize(stream::tick(*b.model, batch, steps, b.t_us).duration_us);
  }
}

// One tick of the sliding window for B sessions (range) in one batch.
void BM_StreamTick(benchmark::State& state) {
  StreamBench b(static_cast<int>(state.range(0)));
  time_ticks(state, b);
  state.counters["per_session_ms"] = benchmark::Counter(
      static_cast<double>(state.range(0)),
      benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_StreamTick)->Arg(1)->Arg(2)->Arg(4)->Arg(8)->Unit(benchmark::kMillisecond);

// One session's tick at 1, 2, 4 and 8 optimiser steps (range): what a step costs against what
// every tick costs once (preparing the warm start, aligning and decoding the solved window).
void BM_StreamTickSteps(benchmark::State& state) {
  StreamBench b(1);
  time_ticks(state, b, static_cast<int>(state.range(0)));
}
BENCHMARK(BM_StreamTickSteps)->Arg(1)->Arg(2)->Arg(4)->Arg(8)->Unit(benchmark::kMillisecond);

// One session's tick for each streaming design (tools/replay/designs): 0, the default, the
// whole window noised alike (A, StreamParams' level); 1, a rolling window, 50 on the solved past
// rising to 250 (B).
void BM_StreamTickDesign(benchmark::State& state) {
  stream::StreamParams params;
  if (state.range(0) == 1) {
    params.noise_t = 250;
    params.past_noise_t = 50;
  }
  state.SetLabel(state.range(0) == 0 ? cat("A uniform ", params.noise_t) : "B rolling 250/50");
  StreamBench b(1, params);
  time_ticks(state, b);
}
BENCHMARK(BM_StreamTickDesign)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

// The per-frame answer: buffer the frame, correct the newest decoded pose (head, two-bone arms,
// fingertip CCD), forward kinematics.
// Arg: the answers' smoothing (stream::PoseFilter) off (0) or on (1, the default).
void BM_StreamAnswer(benchmark::State& state) {
  stream::StreamParams params;
  params.smoothing.enabled = state.range(0) != 0;
  StreamBench b(1, params);
  stream::Session* s = b.sessions.front().get();
  b.advance(1'000'000);
  stream::Session* batch[] = {s};
  stream::tick(*b.model, batch, 1, b.t_us);
  for (auto _ : state) {
    b.t_us += 11'111;
    benchmark::DoNotOptimize(b.observe(*s).keypoints[0].x());
  }
}
BENCHMARK(BM_StreamAnswer)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
