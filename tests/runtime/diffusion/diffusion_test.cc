#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>

#include "diffusion/config.h"
#include "diffusion/ddim.h"
#include "diffusion/denoiser.h"
#include "diffusion/schedule.h"
#include "diffusion/trainer.h"
#include "support/temp_dir.h"

namespace fusion::diffusion {
namespace {

DenoiserConfig toy_config() {
  DenoiserConfig c;
  c.name = "toy";
  c.feature_dim = 6;
  c.frames = 8;
  c.layers = 1;
  c.width = 16;
  c.feedforward = 32;
  c.heads = 2;
  c.dropout = 0;
  return c;
}

TEST(ScheduleTest, CosineScheduleMatchesItsFormula) {
  const NoiseSchedule s;
  EXPECT_EQ(s.steps(), 300);
  auto abar = [](double x) { return std::pow(std::cos((x + 0.008) / 1.008 * M_PI / 2), 2); };
  EXPECT_NEAR(s.alpha_bar(0), abar(1.0 / 300) / abar(0), 1e-12);
  EXPECT_NEAR(s.alpha_bar(149), abar(150.0 / 300) / abar(0), 1e-9);
  EXPECT_LT(s.alpha_bar(299), 1e-4);
  for (int t = 1; t < 300; ++t) EXPECT_LT(s.alpha_bar(t), s.alpha_bar(t - 1));
}

TEST(DdimTest, TimestepsAreEvenAndEndAligned) {
  EXPECT_EQ(ddim_timesteps(300, 1), std::vector<int>({299}));
  const auto ten = ddim_timesteps(300, 10);
  ASSERT_EQ(ten.size(), 10u);
  EXPECT_EQ(ten.front(), 299);
  EXPECT_EQ(ten.back(), 29);
  EXPECT_EQ(ddim_timesteps(300, 300).back(), 0);
}

// A denoiser whose network is a constant: every weight zero but the output bias, so it
// predicts x0 = c whatever x_t.
Denoiser constant_denoiser(const at::Tensor& c) {
  Denoiser d(toy_config());
  std::vector<std::pair<std::string, at::Tensor>> state;
  for (auto [name, t] : d.named_state()) {
    at::Tensor v = name == "output.bias" ? c : torch::zeros_like(t);
    if (name.find("table") != std::string::npos) v = t;  // fixed sinusoid buffers
    state.emplace_back(name, v);
  }
  EXPECT_TRUE(d.load_state(state, "toy").ok());
  return d;
}

TEST(DdimTest, FollowsTheClosedFormUpdate) {
  const at::Tensor c = torch::tensor({0.5f, -1.0f, 0.25f, 2.0f, 0.0f, 1.0f});
  const Denoiser model = constant_denoiser(c);
  const NoiseSchedule schedule;
  torch::manual_seed(0);
  const at::Tensor x_T = torch::randn({2, 8, 6});
  const at::Tensor cd = c.to(torch::kDouble);
  for (int k : {1, 3, 10}) {
    const auto ts = ddim_timesteps(300, k);
    // By hand: x0 = c; x <- sqrt(a') x0 + sqrt(1 - a') (x - sqrt(a) x0) / sqrt(1 - a); the last
    // step returns x0.
    at::Tensor x = x_T.to(torch::kDouble), x0;
    for (size_t i = 0; i < ts.size(); ++i) {
      const double a = schedule.alpha_bar(ts[i]);
      x0 = cd.expand_as(x);
      if (i + 1 == ts.size()) break;
      const double ap = schedule.alpha_bar(ts[i + 1]);
      x = std::sqrt(ap) * x0 + std::sqrt(1 - ap) * (x - std::sqrt(a) * x0) / std::sqrt(1 - a);
    }
    const at::Tensor out = ddim_sample(model, schedule, x_T, {k, false});
    EXPECT_LT((out.to(torch::kDouble) - x0).abs().max().item<double>(), 1e-4) << "K = " << k;
  }
}

// A denoiser whose F has something to say: weights drawn from N(0, 0.3).
Denoiser with_random_weights(const DenoiserConfig& c) {
  Denoiser model(c);
  torch::NoGradGuard no_grad;
  for (auto& p : model.parameters()) p.normal_(0, 0.3);
  return model;
}

TEST(DenoiserTest, UntrainedModelPredictsTheDataMean) {
  // The output layer starts at zero: x0 = 0, the normalised data's mean, at every level.
  const Denoiser model(toy_config());
  torch::manual_seed(4);
  const at::Tensor x = torch::randn({1, 8, 6});
  for (int t : {0, 100, 299}) {
    const at::Tensor out = model.forward(x, torch::tensor({t}, torch::kLong));
    EXPECT_LT(out.abs().max().item<float>(), 1e-7f) << "t = " << t;
  }
}

TEST(DenoiserTest, PerFrameLevelsAgreeWithOnePerWindow) {
  torch::manual_seed(5);
  const Denoiser model = with_random_weights(toy_config());
  const at::Tensor x = torch::randn({2, 8, 6});
  const at::Tensor one = torch::tensor({40, 210}, torch::kLong);
  const at::Tensor framed = one.unsqueeze(1).expand({2, 8});
  EXPECT_TRUE(torch::allclose(model.forward(x, one), model.forward(x, framed), 1e-5, 1e-6));
  // A different level on one frame changes that frame's prediction.
  at::Tensor ramp = framed.clone();
  ramp[0][7] = 290;
  const at::Tensor changed = (model.forward(x, ramp) - model.forward(x, framed)).abs();
  EXPECT_GT(changed[0][7].max().item<float>(), 1e-3f);
}

TEST(DenoiserTest, ADeepenedNetworkComputesTheSameAndItsNewLayersLearn) {
  torch::manual_seed(6);
  const Denoiser trained = with_random_weights(toy_config());
  Denoiser deeper = deepened(trained, 2);
  EXPECT_EQ(deeper.config().layers, 3);
  EXPECT_GT(deeper.parameter_count(), trained.parameter_count());
  const at::Tensor x = torch::randn({2, 8, 6});
  const at::Tensor t = torch::tensor({30, 260}, torch::kLong);
  const at::Tensor before = trained.forward(x, t);
  EXPECT_TRUE(torch::allclose(deeper.forward(x, t), before, 1e-5, 1e-6));
  // The new layers' branch ends start at zero and take a gradient; one step moves the output.
  std::map<std::string, at::Tensor> state;
  for (const auto& [name, tensor] : deeper.named_state()) state.emplace(name, tensor);
  ASSERT_EQ(state.count("layer2.mlp2.weight"), 1u);
  EXPECT_EQ(state["layer2.mlp2.weight"].abs().max().item<float>(), 0.0f);
  EXPECT_GT(state["layer2.mlp1.weight"].abs().max().item<float>(), 0.0f);
  for (const auto& p : deeper.parameters()) p.set_requires_grad(true);
  deeper.forward(x, t).square().sum().backward();
  EXPECT_GT(state["layer2.mlp2.weight"].grad().abs().max().item<float>(), 0.0f);
  EXPECT_GT(state["layer1.projection.weight"].grad().abs().max().item<float>(), 0.0f);
  {
    torch::NoGradGuard no_grad;
    for (const auto& p : deeper.parameters()) p.sub_(0.01 * p.grad());
  }
  EXPECT_FALSE(torch::allclose(deeper.forward(x, t), before, 1e-4, 1e-5));
}

TEST(DenoiserTest, TheSkipPathBlendsFWithTheInputByTheirErrors) {
  torch::manual_seed(6);
  DenoiserConfig c = toy_config();
  const Denoiser plain = with_random_weights(c);
  c.skip_error = 0.1;
  Denoiser skipped(c);
  ASSERT_TRUE(skipped.load_state(plain.named_state(), "plain").ok());
  const NoiseSchedule schedule;
  const at::Tensor x = torch::randn({2, 8, 6});
  // The formula, frame by frame (x and f: (B, D) at level t).
  const auto blend = [&](const at::Tensor& x_t, const at::Tensor& f, int t) {
    const double a = schedule.alpha_bar(t);
    const double gain = std::sqrt(a) * 0.01 / (a * 0.01 + 1 - a);
    return gain * x_t + (1 - gain * std::sqrt(a)) * f;
  };
  // One level a window, and one per frame.
  const std::vector<int64_t> levels = {0, 20, 150, 299, 5, 275, 60, 100};
  for (int t : {0, 20, 150, 299}) {
    const at::Tensor level = torch::tensor({t, t}, torch::kLong);
    EXPECT_TRUE(
        skipped.forward(x, level).allclose(blend(x, plain.forward(x, level), t), 1e-5, 1e-6))
        << "t = " << t;
  }
  const at::Tensor framed = torch::tensor(levels, torch::kLong).repeat({2, 1});
  const at::Tensor f = plain.forward(x, framed), x0 = skipped.forward(x, framed);
  for (int i = 0; i < 8; ++i) {
    const at::Tensor expected = blend(x.select(1, i), f.select(1, i), static_cast<int>(levels[i]));
    EXPECT_TRUE(x0.select(1, i).allclose(expected, 1e-5, 1e-6)) << "frame " << i;
  }
  // At t = 0 the input decides (its noise, 0.012, is far below F's 0.1); at the stream's 275
  // F does, within 0.3% of its x0.
  const auto out_at = [&](int t) {
    const at::Tensor level = torch::tensor({t, t}, torch::kLong);
    return std::pair{skipped.forward(x, level), plain.forward(x, level)};
  };
  const auto [clean, f0] = out_at(0);
  EXPECT_LT((clean - x).abs().max().item<double>(), 0.03 * (1 + f0.abs().max().item<double>()));
  const auto [noisy, f275] = out_at(275);
  EXPECT_LT((noisy - f275).abs().max().item<double>(),
            3e-3 * (x.abs().max().item<double>() + f275.abs().max().item<double>()));
  // The error travels with the config; none is written when there is no skip path.
  const auto back = denoiser_config_from_json(c.to_json(), "round trip");
  ASSERT_TRUE(back.ok()) << back.status().to_string();
  EXPECT_DOUBLE_EQ(back->skip_error, 0.1);
  EXPECT_EQ(toy_config().to_json().find("skip_error"), std::string::npos);
}

TEST(DdimTest, FramesAtLevelZeroComeBackAsTheyWentIn) {
  // The constant denoiser predicts c everywhere; a frame at level 0 is clean context and keeps
  // its own value, through one pass or several.
  const at::Tensor c = torch::tensor({0.5f, -1.0f, 0.25f, 2.0f, 0.0f, 1.0f});
  const Denoiser model = constant_denoiser(c);
  const NoiseSchedule schedule;
  torch::manual_seed(1);
  const at::Tensor x_t = torch::randn({1, 8, 6});
  const at::Tensor levels = torch::tensor({0, 0, 0, 50, 100, 150, 200, 250}).view({1, 8});
  for (int k : {1, 2}) {
    const at::Tensor x0 = ddim_sample_levels(model, schedule, x_t, levels, k);
    EXPECT_TRUE(x0.narrow(1, 0, 3).equal(x_t.narrow(1, 0, 3))) << "K = " << k;
    EXPECT_TRUE(x0.narrow(1, 3, 5).allclose(c.expand({1, 5, 6}))) << "K = " << k;
  }
}

TEST(DdimTest, GradientToTheNoiseMatchesFiniteDifferences) {
  torch::manual_seed(1);
  Denoiser model(toy_config());
  const NoiseSchedule schedule;
  const at::Tensor x_T = torch::randn({1, 8, 6});
  const at::Tensor weights = torch::randn({1, 8, 6});
  auto objective = [&](const at::Tensor& x, bool checkpoint) {
    return (ddim_sample(model, schedule, x, {4, checkpoint}) * weights).sum();
  };
  at::Tensor x = x_T.clone().requires_grad_(true);
  objective(x, false).backward();
  const at::Tensor grad = x.grad().clone();
  at::Tensor xc = x_T.clone().requires_grad_(true);
  objective(xc, true).backward();
  EXPECT_LT((xc.grad() - grad).abs().max().item<float>(), 1e-5f)
      << "checkpointing changed the gradient";
  torch::NoGradGuard no_grad;
  const double h = 1e-2;
  for (int i : {0, 7, 20, 47}) {
    at::Tensor plus = x_T.clone(), minus = x_T.clone();
    plus.view(-1)[i] += h;
    minus.view(-1)[i] -= h;
    const double fd =
        (objective(plus, false).item<double>() - objective(minus, false).item<double>()) / (2 * h);
    EXPECT_NEAR(grad.view(-1)[i].item<double>(), fd, 2e-2 * std::max(1.0, std::abs(fd))) << i;
  }
}

TEST(DenoiserTest, ConfigsHaveTheirSizes) {
  const auto paper = denoiser_config("paper");
  ASSERT_TRUE(paper.ok());
  const Denoiser d(*paper);
  // The paper quotes about 19.7M parameters.
  EXPECT_NEAR(static_cast<double>(d.parameter_count()), 19.7e6, 0.6e6);
  const auto out = d.forward(torch::randn({2, 120, 508}), torch::tensor({0, 299}, torch::kLong));
  EXPECT_EQ(out.sizes(), (std::vector<int64_t>{2, 120, 508}));
}

TEST(DenoiserTest, BadConfigsSayWhy) {
  EXPECT_NE(denoiser_config("huge").status().message().find("not a size name"), std::string::npos);
  const auto bad = denoiser_config_from_json(R"({"width": 250, "heads": 4})", "c.json");
  EXPECT_NE(bad.status().message().find("width 250 is not a multiple of heads 4"),
            std::string::npos);
  const auto unknown = denoiser_config_from_json(R"({"depth": 3})", "c.json");
  EXPECT_NE(unknown.status().message().find("unknown key 'depth'"), std::string::npos);
  const auto skip = denoiser_config_from_json(R"({"skip_error": 2})", "c.json");
  EXPECT_NE(skip.status().message().find("c.json: 'skip_error' must be in [0, 1]"),
            std::string::npos);
}

// Windows of a smooth signal the toy model can learn.
at::Tensor toy_data(int64_t n) {
  const auto t = torch::linspace(0, 1, 8).view({1, 8, 1});
  const auto phase = torch::rand({n, 1, 6}) * 6.28;
  return torch::sin(t * 6.28 + phase);
}

// A trainer on the toy config with unit statistics and batches of 8 windows.
Trainer toy_trainer(TrainOptions options = {}) {
  options.batch = 8;
  return Trainer(toy_config(), options, torch::zeros({6}), torch::ones({6}));
}

// One step on batch s of the data: windows [8s, 8s + 8). Returns the step's total loss.
double step_on_batch(Trainer& trainer, const at::Tensor& data, int s) {
  return trainer.step(data.slice(0, 8 * s, 8 * s + 8)).total;
}

TEST(TrainerTest, LossFallsOnATinyDataset) {
  torch::manual_seed(2);
  DenoiserConfig c = toy_config();
  c.width = 32;
  c.feedforward = 64;
  TrainOptions o;
  o.learning_rate = 3e-3;
  o.batch = 16;
  o.warmup_steps = 1;
  o.ema_decay = 0.8;
  Trainer trainer(c, o, torch::zeros({6}), torch::ones({6}));
  const at::Tensor data = toy_data(256);
  const double before = trainer.evaluate(data.slice(0, 0, 64), 7).total;
  for (int s = 0; s < 200; ++s)
    trainer.step(data.index_select(0, torch::randint(256, {16}, torch::kLong)));
  const double after = trainer.evaluate(data.slice(0, 0, 64), 7).total;
  EXPECT_LT(after, 0.7 * before) << before << " -> " << after;
  EXPECT_EQ(trainer.steps_done(), 200);
}

TEST(TrainerTest, ResumeGivesBitIdenticalNextSteps) {
  testing::ScopedTempDir dir;
  torch::manual_seed(3);
  Trainer a = toy_trainer();
  const at::Tensor data = toy_data(64);
  for (int s = 0; s < 3; ++s) step_on_batch(a, data, s);
  ASSERT_TRUE(a.save(dir.file("c.pt"), R"({"note": "test"})").ok());
  // The original goes on...
  std::vector<double> expected;
  for (int s = 3; s < 6; ++s) expected.push_back(step_on_batch(a, data, s));
  // ...and so does the resumed one, with the generator state restored from the file.
  auto b = Trainer::resume(dir.file("c.pt"));
  ASSERT_TRUE(b.ok()) << b.status().to_string();
  EXPECT_EQ(b->steps_done(), 3);
  for (int s = 3; s < 6; ++s) EXPECT_EQ(step_on_batch(*b, data, s), expected[s - 3]);
  const auto pa = a.model().parameters(), pb = b->model().parameters();
  for (size_t i = 0; i < pa.size(); ++i) EXPECT_TRUE(torch::equal(pa[i], pb[i]));
  const auto ea = a.averaged_model().parameters(), eb = b->averaged_model().parameters();
  for (size_t i = 0; i < ea.size(); ++i) EXPECT_TRUE(torch::equal(ea[i], eb[i]));
  const auto prior = load_prior(dir.file("c.pt"));
  ASSERT_TRUE(prior.ok());
  EXPECT_EQ(prior->metadata_json, R"({"note": "test"})");
  EXPECT_FALSE(prior->denoiser->is_training());
}

// A new run from an exported prior starts from its averaged weights (as both the trained and
// the averaged ones), its statistics and its step, with its schedule counted from there.
TEST(TrainerTest, ARunFromAPriorStartsAtItsAveragedWeightsAndStep) {
  testing::ScopedTempDir dir;
  torch::manual_seed(5);
  Trainer a = toy_trainer();
  const at::Tensor data = toy_data(64);
  for (int s = 0; s < 3; ++s) step_on_batch(a, data, s);
  ASSERT_TRUE(a.export_prior(dir.file("p.pt"), "{}").ok());
  auto prior = load_prior(dir.file("p.pt"));
  ASSERT_TRUE(prior.ok()) << prior.status().to_string();
  TrainOptions options;
  options.batch = 8;
  options.warmup_steps = 4;
  Trainer b = Trainer::from_prior(*prior, options);
  EXPECT_EQ(b.steps_done(), 3);
  EXPECT_EQ(b.options().schedule_start, 3);
  const auto averaged = a.averaged_model().parameters(), trained = b.model().parameters(),
             started = b.averaged_model().parameters();
  for (size_t i = 0; i < averaged.size(); ++i) {
    EXPECT_TRUE(torch::equal(averaged[i], trained[i]));
    EXPECT_TRUE(torch::equal(averaged[i], started[i]));
  }
  // The first step is the warm-up's first: a quarter of the peak.
  EXPECT_DOUBLE_EQ(b.options().learning_rate_at(b.steps_done()), options.learning_rate / 4);
  EXPECT_TRUE(std::isfinite(step_on_batch(b, data, 3)));
  EXPECT_EQ(b.steps_done(), 4);
  EXPECT_FALSE(torch::equal(b.model().parameters()[0], averaged[0]));
}

// A run moved to a GPU is reproducible there (its noise and dropout come from the device's
// generator, seeded each step from the CPU's), and its checkpoint resumes on the CPU with the
// weights it had. Runs where LibTorch has CUDA: the device machine's build
// (tools/device/train.sh builds and runs this suite there); skipped on a CPU LibTorch.
TEST(TrainerTest, ARunOnAGpuIsReproducibleAndSavesForTheCpu) {
  if (!torch::cuda::is_available()) GTEST_SKIP() << "this LibTorch sees no CUDA device";
  testing::ScopedTempDir dir;
  torch::manual_seed(3);
  Trainer a = toy_trainer();
  const at::Tensor data = toy_data(64);
  for (int s = 0; s < 2; ++s) step_on_batch(a, data, s);
  ASSERT_TRUE(a.save(dir.file("c.pt"), "{}").ok());
  const at::Tensor on_gpu = data.to(torch::kCUDA);
  std::vector<double> first, second;
  std::vector<at::Tensor> saved;  // the first run's weights at its save, on the CPU
  for (std::vector<double>* losses : {&first, &second}) {
    auto b = Trainer::resume(dir.file("c.pt"));  // restores the CPU generator
    ASSERT_TRUE(b.ok()) << b.status().to_string();
    b->to(torch::kCUDA);
    for (int s = 2; s < 5; ++s) losses->push_back(step_on_batch(*b, on_gpu, s));
    if (losses == &first) {
      ASSERT_TRUE(b->save(dir.file("g.pt"), "{}").ok());
      for (const auto& p : b->model().parameters()) saved.push_back(p.cpu().clone());
    }
    EXPECT_TRUE(b->model().parameters()[0].is_cuda());
  }
  for (size_t i = 0; i < first.size(); ++i) {
    EXPECT_TRUE(std::isfinite(first[i]));
    EXPECT_NEAR(first[i], second[i], 1e-5 * std::abs(first[i]));
  }
  auto c = Trainer::resume(dir.file("g.pt"));
  ASSERT_TRUE(c.ok()) << c.status().to_string();
  EXPECT_EQ(c->steps_done(), 5);
  const auto resumed = c->model().parameters();
  ASSERT_EQ(resumed.size(), saved.size());
  for (size_t i = 0; i < saved.size(); ++i) {
    EXPECT_TRUE(resumed[i].is_cpu());
    EXPECT_TRUE(torch::equal(resumed[i], saved[i]));
  }
  // The resumed file goes on on the CPU, its AdamW moments with it.
  EXPECT_TRUE(std::isfinite(step_on_batch(*c, data, 5)));
}

TEST(TrainerTest, LearningRateWarmsUpThenFollowsACosine) {
  TrainOptions o;
  o.learning_rate = 1e-3;
  o.warmup_steps = 10;
  o.decay_steps = 110;
  o.final_lr_fraction = 0.1;
  EXPECT_DOUBLE_EQ(o.learning_rate_at(0), 1e-4);
  EXPECT_DOUBLE_EQ(o.learning_rate_at(9), 1e-3);
  EXPECT_NEAR(o.learning_rate_at(10), 1e-3, 1e-12);
  EXPECT_NEAR(o.learning_rate_at(60), 0.55e-3, 1e-12);  // half way: the mean of peak and floor
  EXPECT_NEAR(o.learning_rate_at(110), 1e-4, 1e-12);
  EXPECT_NEAR(o.learning_rate_at(5000), 1e-4, 1e-12);
  // A restart at step 5000 runs the same schedule again from there.
  o.schedule_start = 5000;
  EXPECT_DOUBLE_EQ(o.learning_rate_at(5000), 1e-4);
  EXPECT_DOUBLE_EQ(o.learning_rate_at(5009), 1e-3);
  EXPECT_NEAR(o.learning_rate_at(5060), 0.55e-3, 1e-12);
  EXPECT_NEAR(o.learning_rate_at(5110), 1e-4, 1e-12);
  const auto round_trip = TrainOptions::from_json(o.to_json(), "options");
  ASSERT_TRUE(round_trip.ok()) << round_trip.status().to_string();
  EXPECT_EQ(round_trip->schedule_start, 5000);
}

TEST(TrainerTest, ARestartedScheduleIsSavedWithTheCheckpoint) {
  testing::ScopedTempDir dir;
  torch::manual_seed(4);
  Trainer a = toy_trainer();
  const at::Tensor data = toy_data(16);
  for (int s = 0; s < 2; ++s) step_on_batch(a, data, s);
  a.restart_schedule(5e-4, 4, 20, 0);
  EXPECT_EQ(a.options().schedule_start, 2);
  EXPECT_DOUBLE_EQ(a.options().learning_rate_at(2), 5e-4 / 4);  // the warm-up's first step
  ASSERT_TRUE(a.save(dir.file("c.pt"), "{}").ok());
  auto b = Trainer::resume(dir.file("c.pt"));
  ASSERT_TRUE(b.ok()) << b.status().to_string();
  EXPECT_EQ(b->options().schedule_start, 2);
  EXPECT_DOUBLE_EQ(b->options().learning_rate, 5e-4);
  EXPECT_EQ(b->options().decay_steps, 20);
}

TEST(TrainerTest, ABranchTrainsOnlyTheNoiseLevelsFromItsMinimum) {
  testing::ScopedTempDir dir;
  torch::manual_seed(5);
  Trainer a = toy_trainer();
  EXPECT_LT(a.draw_levels(64, 20).min().item<int64_t>(), 100);
  a.restart_schedule(5e-4, 4, 20, 200);
  ASSERT_TRUE(a.save(dir.file("c.pt"), "{}").ok());
  auto b = Trainer::resume(dir.file("c.pt"));
  ASSERT_TRUE(b.ok()) << b.status().to_string();
  EXPECT_EQ(b->options().min_level, 200);
  // Every mix: one level a window, independent per frame and ramps.
  const at::Tensor levels = b->draw_levels(256, 20);
  EXPECT_GE(levels.min().item<int64_t>(), 200);
  EXPECT_EQ(levels.max().item<int64_t>(), kDiffusionSteps - 1);  // and up to the top
}

TEST(TrainerTest, ABranchWithASkipPathKeepsItsWeightsAndSavesIt) {
  testing::ScopedTempDir dir;
  torch::manual_seed(7);
  Trainer a = toy_trainer();
  const at::Tensor data = toy_data(16);
  for (int s = 0; s < 2; ++s) step_on_batch(a, data, s);
  const auto before = a.averaged_model().parameters()[0].clone();
  const at::Tensor x = torch::randn({1, 8, 6});
  const at::Tensor t = torch::tensor({0}, torch::kLong);
  const at::Tensor without = a.averaged_model().forward(x, t);
  a.set_skip_error(0.1);
  EXPECT_TRUE(torch::equal(a.averaged_model().parameters()[0], before));
  EXPECT_FALSE(a.averaged_model().forward(x, t).allclose(without));
  ASSERT_TRUE(a.save(dir.file("c.pt"), "{}").ok());
  ASSERT_TRUE(a.export_prior(dir.file("p.pt"), "{}").ok());
  auto b = Trainer::resume(dir.file("c.pt"));
  ASSERT_TRUE(b.ok()) << b.status().to_string();
  EXPECT_DOUBLE_EQ(b->model().config().skip_error, 0.1);
  const auto prior = load_prior(dir.file("p.pt"));
  ASSERT_TRUE(prior.ok()) << prior.status().to_string();
  EXPECT_DOUBLE_EQ(prior->denoiser->config().skip_error, 0.1);
  // The loaded model predicts what the branch did.
  EXPECT_TRUE(prior->denoiser->forward(x, t).allclose(a.averaged_model().forward(x, t)));
}

TEST(TrainerTest, RescaledFeaturesAreTheSameFunctionOfTheMotionAndAreSaved) {
  testing::ScopedTempDir dir;
  torch::manual_seed(8);
  TrainOptions o;
  o.batch = 8;
  const at::Tensor mean = torch::randn({6}), std = torch::rand({6}) + 0.5;
  Trainer a(toy_config(), o, mean, std);
  a.set_skip_error(0.1);
  const at::Tensor data = toy_data(16);
  for (int s = 0; s < 2; ++s) step_on_batch(a, data, s);
  // x0 of a noised motion, in the motion's own units, at a nearly clean and a noisy level.
  const at::Tensor motion = torch::randn({2, 8, 6});
  const at::Tensor t = torch::tensor({3, 200}, torch::kLong);
  const auto x0 = [&](const Trainer& tr, const Denoiser& d) {
    return d.forward((motion - tr.mean()) / tr.std(), t) * tr.std() + tr.mean();
  };
  const at::Tensor trained = x0(a, a.model()), averaged = x0(a, a.averaged_model());
  const at::Tensor k = torch::tensor({1.0f, 3.0f, 1.0f, 1.0f, 0.5f, 1.0f});
  a.rescale_features(k);
  EXPECT_TRUE(a.std().allclose(std / k));
  EXPECT_TRUE(x0(a, a.model()).allclose(trained, 1e-5, 1e-5));
  EXPECT_TRUE(x0(a, a.averaged_model()).allclose(averaged, 1e-5, 1e-5));
  // It trains on, and the scale is the checkpoint's and the inference file's.
  EXPECT_TRUE(std::isfinite(step_on_batch(a, data, 0)));
  ASSERT_TRUE(a.save(dir.file("c.pt"), "{}").ok());
  ASSERT_TRUE(a.export_prior(dir.file("p.pt"), "{}").ok());
  auto b = Trainer::resume(dir.file("c.pt"));
  ASSERT_TRUE(b.ok()) << b.status().to_string();
  EXPECT_TRUE(b->std().allclose(std / k));
  const auto prior = load_prior(dir.file("p.pt"));
  ASSERT_TRUE(prior.ok()) << prior.status().to_string();
  EXPECT_TRUE(prior->std.allclose(std / k));
}

TEST(TrainerTest, PriorsUseTheAveragedWeights) {
  testing::ScopedTempDir dir;
  torch::manual_seed(6);
  TrainOptions o;
  o.warmup_steps = 1;
  o.learning_rate = 1e-2;
  o.ema_decay = 0.5;
  Trainer trainer = toy_trainer(o);
  const at::Tensor data = toy_data(32);
  for (int s = 0; s < 4; ++s) step_on_batch(trainer, data, s);
  // The average lags the weights.
  const auto raw = trainer.model().parameters(), average = trainer.averaged_model().parameters();
  EXPECT_FALSE(torch::equal(raw[0], average[0]));
  ASSERT_TRUE(trainer.save(dir.file("train.pt"), "{}").ok());
  ASSERT_TRUE(trainer.export_prior(dir.file("prior.pt"), "{}").ok());
  // Both files load as the average; the exported one has no optimiser state to resume from.
  for (const char* file : {"train.pt", "prior.pt"}) {
    const auto prior = load_prior(dir.file(file));
    ASSERT_TRUE(prior.ok()) << prior.status().to_string();
    const auto loaded = prior->denoiser->parameters();
    for (size_t i = 0; i < loaded.size(); ++i) EXPECT_TRUE(torch::equal(loaded[i], average[i]));
  }
  EXPECT_LT(std::filesystem::file_size(dir.file("prior.pt")),
            std::filesystem::file_size(dir.file("train.pt")) / 2);
  EXPECT_FALSE(Trainer::resume(dir.file("prior.pt")).ok());
}

TEST(TrainerTest, CorruptOrMissingCheckpointsSayWhat) {
  testing::ScopedTempDir dir;
  const auto missing = load_prior(dir.file("none.pt"));
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("no such checkpoint"), std::string::npos);
  std::ofstream(dir.file("bad.pt")) << "this is not a checkpoint";
  const auto bad = Trainer::resume(dir.file("bad.pt"));
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("not a readable fusion checkpoint"), std::string::npos);
}

}  // namespace
}  // namespace fusion::diffusion
