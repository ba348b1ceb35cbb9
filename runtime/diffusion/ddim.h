// Deterministic DDIM sampling (eta = 0) with an x0-predicting denoiser, any number of steps K
// from 1 to T, differentiable end to end (DNO back-propagates from the decoded motion to x_T).
//
// The K timesteps are spread evenly and end-aligned: T-1, T-1-T/K, ... (for K = 10 and T = 300:
// 299, 269, ..., 29). Each step predicts x0 from x_t, then
//   eps = (x_t - sqrt(abar_t) x0) / sqrt(1 - abar_t),
//   x_prev = sqrt(abar_prev) x0 + sqrt(1 - abar_prev) eps,
// and the last step returns its x0.
#pragma once

#include <ATen/core/Tensor.h>

#include <vector>

#include "diffusion/denoiser.h"
#include "diffusion/schedule.h"

namespace fusion::diffusion {

// The K timesteps, first (noisiest) first, spread evenly from `start` (default T - 1, pure
// noise) down. 1 <= k <= start + 1.
std::vector<int> ddim_timesteps(int total_steps, int k, int start = -1);

struct DdimOptions {
  int steps = 10;
  // Recompute each step's activations in the backward pass instead of keeping them: memory of
  // one step instead of K. Gradients then flow to x_T only, not to the denoiser's parameters.
  bool checkpoint = false;
  // The noise level the chain starts from: T - 1 (pure noise) unless set, as when x_T is a
  // motion noised part of the way (a warm start in motion space).
  int start = -1;
};

// x_T (B, N, D) -> x0 (B, N, D). Records the graph when x_T requires grad (or the parameters do).
at::Tensor ddim_sample(const Denoiser& model, const NoiseSchedule& schedule, const at::Tensor& x_T,
                       const DdimOptions& options = {});

// A chain whose noise level differs per frame: x_t (B, N, D) at levels (B, N) int64 -> x0
// (B, N, D) in K steps, frame i going through floor(level_i (K - k) / K) for k = 0..K-1 (a frame
// whose level stays put keeps its state). A frame at level 0 is clean context: it comes back as
// it went in (the network still sees it). K = 1 is one network pass. Differentiable.
at::Tensor ddim_sample_levels(const Denoiser& model, const NoiseSchedule& schedule,
                              const at::Tensor& x_t, const at::Tensor& levels, int k);

// One update from step t to t_prev (t_prev < 0: return the x0 prediction).
at::Tensor ddim_step(const Denoiser& model, const NoiseSchedule& schedule, const at::Tensor& x_t,
                     int t, int t_prev);

}  // namespace fusion::diffusion
