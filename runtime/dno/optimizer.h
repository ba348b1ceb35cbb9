// Diffusion noise optimisation: Adam on the initial noise z of a K-step DDIM chain so that the
// decoded motion meets a task (paper, section 3.5; the DNO reference's optimiser).
//
// A schedule is data: stages run one after the other, each with its step count, DDIM steps,
// learning rate (linear warm-up, cosine decay over the last `decay` steps), and a weight per
// objective name (objectives without a weight are off in that stage). Each step normalises the
// gradient to unit length per window. A stage starts from the best z of the previous one with
// a fresh optimiser; the run stops early when the weighted loss falls below `tolerance`.
#pragma once

#include <ATen/core/Tensor.h>

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "body/kinematics_torch.h"
#include "core/status.h"
#include "diffusion/trainer.h"
#include "dno/objectives.h"

namespace fusion::dno {

struct Stage {
  int steps = 800;
  int ddim_steps = 10;
  double learning_rate = 4e-2;
  int warmup = 30;
  int decay = 50;
  std::map<std::string, double> weights;
  int start_t = -1;  // the chain's first noise level; -1: pure noise (T - 1)
  // This stage's passes in bf16 (Schedule::bf16); unset: the schedule's choice. A schedule in
  // bf16 but its last stage (fusion-eval --precision mixed) explores at bf16's speed and ends
  // on FP32 passes, which decide what the optimisation returns (unless a tolerance stops it in
  // an earlier stage).
  std::optional<bool> bf16 = std::nullopt;
  // Adam's decay rates of its first and second moments (torch::optim::Adam's defaults).
  double beta1 = 0.9;
  double beta2 = 0.999;
};

struct Schedule {
  std::string name;
  std::vector<Stage> stages;
  double tolerance = 0;  // stop when the weighted loss is below this; 0 never stops early
  // The denoiser's passes under LibTorch's CPU autocast (bf16 matrix products), the objectives
  // and the optimiser in FP32.
  bool bf16 = false;

  // Whether a stage's passes run in bf16.
  bool stage_bf16(const Stage& stage) const { return stage.bf16.value_or(bf16); }
};

// The paper's two stages of 800 steps, K = 10, weights likelihood/foot/foot_height/close =
// 0.5/0.5/0.5/1 then 0.1/0.1/0.1/1 (decorrelation 1, other task terms 1 in both).
Schedule paper_schedule();
// The same shape with 1/50 of the network passes: 2 stages of 80 steps at K = 2, the second
// with the smoothness term at 100, and the foot-skating term at 100 in both.
Schedule fast_schedule();
// `fast`'s stages without the smoothness term, for the applications (self-contact plans, objects),
// whose feet nothing tracks.
Schedule plans_schedule();
// "paper", "fast", "plans", or a JSON file: {"name": ..., "tolerance": ..., "bf16": ...,
// "stages": [{"steps": ..., "ddim_steps": ..., "learning_rate": ..., "warmup": ..., "decay": ...,
// "start_t": ..., "beta1": ..., "beta2": ..., "bf16": ..., "weights": {...}}]}.
Result<Schedule> schedule(const std::string& name_or_file);

// A warm start in motion space: z is then the noise of a known clean motion noised part of the
// way, per frame x_t = sqrt(abar_t) x0 + sqrt(1 - abar_t) z, and a chain with per-frame levels
// (ddim_sample_levels) decodes it. z stays standard normal, so the likelihood and decorrelation
// terms keep their meaning, while the motion starts from x0 rather than from the data mean.
struct WarmStart {
  at::Tensor x0;      // (B, N, D) normalised clean motion
  at::Tensor levels;  // (B, N) int64 noise level of each frame
};

struct DnoResult {
  at::Tensor z;                // (B, N, D) best noise
  at::Tensor features;         // (B, N, 508) its decoded, denormalised features
  std::vector<double> losses;  // weighted loss per evaluation (steps + 1 per stage)
  int steps = 0;               // optimiser updates taken
};

// Decodes z through the prior with K DDIM steps (canonical frame, floor 0); from the warm start
// when one is given (then start_t is unused).
Evaluation evaluate(const diffusion::Prior& prior, const body::TorchBody& body, const at::Tensor& z,
                    int ddim_steps, bool sites, int start_t = -1, const WarmStart* warm = nullptr,
                    bool bf16 = false);

// Adam's moments of z, carried from one optimize() to the next (the streaming tick's, which
// shifts them with its window): m and v (B, N, D) as z, and each frame's update count (B, N, 1),
// which its bias correction counts from. Undefined tensors start at zero: Adam's own start.
struct AdamMoments {
  at::Tensor m, v, steps;
};

// Adam on the noise z (B, N, D) from z0 through each stage of the schedule, keeping the best
// evaluation of each stage. The prior is frozen (diffusion::Prior::freeze; load_prior's is):
// gradients flow to z alone. With `moments` (a one-stage schedule), Adam starts from them and
// leaves its last moments there.
DnoResult optimize(const diffusion::Prior& prior, const body::TorchBody& body, const Task& task,
                   const at::Tensor& z0, const Schedule& schedule, const WarmStart* warm = nullptr,
                   AdamMoments* moments = nullptr);

}  // namespace fusion::dno
