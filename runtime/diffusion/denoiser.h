// The FUSION denoiser: a transformer encoder that predicts the clean motion x0 from a noisy
// window x_t and its diffusion step t (paper, figure 2; supplementary):
//   frames (B, N, D) --Linear--> tokens (B, N, W); t --sinusoid--Linear-SiLU-Linear--> one
//   token, prepended; sinusoidal positional encoding added to all N + 1 tokens; post-norm
//   encoder layers (GELU, dropout); the time token dropped; Linear back to D.
//
// LibTorch stays out of this header (pimpl). A Denoiser is used by one thread at a time; its
// parameters may be shared read-only by copies made with clone().
#pragma once

#include <ATen/core/Tensor.h>

#include <memory>
#include <string>
#include <vector>

#include "core/status.h"
#include "diffusion/config.h"

namespace fusion::diffusion {

class Denoiser {
 public:
  explicit Denoiser(const DenoiserConfig& config);
  ~Denoiser();
  Denoiser(Denoiser&&) noexcept;
  Denoiser& operator=(Denoiser&&) noexcept;

  // x_t (B, N, D) float, N <= config.frames; t (B,) int64 in [0, T). Returns x0 (B, N, D).
  at::Tensor forward(const at::Tensor& x_t, const at::Tensor& t) const;

  const DenoiserConfig& config() const { return config_; }
  std::vector<at::Tensor> parameters() const;
  int64_t parameter_count() const;
  // Training mode turns dropout on; evaluation (the default after loading) turns it off.
  void train(bool on);
  bool is_training() const;

  // Named parameters and buffers, for checkpoints.
  std::vector<std::pair<std::string, at::Tensor>> named_state() const;
  // Copies values into this model's tensors; every name must match with its shape.
  Status load_state(const std::vector<std::pair<std::string, at::Tensor>>& state,
                    const std::string& what);

 private:
  struct Impl;
  DenoiserConfig config_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace fusion::diffusion
