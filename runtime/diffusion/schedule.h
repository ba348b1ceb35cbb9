// The noise schedule: T = 300 steps, cosine ("squaredcos_cap_v2"):
//   beta_i = min(1 - abar((i + 1) / T) / abar(i / T), 0.999),
//   abar(s) = cos^2(((s + 0.008) / 1.008) pi / 2),
// and alpha_bar_t = prod_{i <= t} (1 - beta_i). The denoiser predicts x0. Immutable.
#pragma once

#include <ATen/core/Tensor.h>

namespace fusion::diffusion {

inline constexpr int kDiffusionSteps = 300;

class NoiseSchedule {
 public:
  explicit NoiseSchedule(int steps = kDiffusionSteps);

  int steps() const { return steps_; }
  // (T,) float64.
  const at::Tensor& alpha_bar() const { return alpha_bar_; }
  double alpha_bar(int t) const { return alpha_bar_values_[static_cast<size_t>(t)]; }

  // x_t = sqrt(abar_t) x0 + sqrt(1 - abar_t) noise; t (B,) or (B, N) int64 (a level per window
  // or per frame), x0 and noise (B, N, ...).
  at::Tensor add_noise(const at::Tensor& x0, const at::Tensor& noise, const at::Tensor& t) const;

 private:
  int steps_;
  at::Tensor alpha_bar_;
  std::vector<double> alpha_bar_values_;
};

}  // namespace fusion::diffusion
