// The FUSION denoiser: a transformer encoder that predicts the clean motion x0 from a noisy
// window x_t and its diffusion step t (paper, figure 2; supplementary), preconditioned as in
// EDM (Karras et al., 2022) so that at low noise it only learns a correction:
//
//   x0 = c_skip(t) x_t + c_out(t) F(c_in(t) x_t, t),   with s = sigma_data and a = abar_t:
//   c_in = 1 / sqrt(1 - a + a s^2),  c_skip = s^2 sqrt(a) c_in^2,  c_out = s sqrt(1 - a) c_in
//
// (the variance-preserving form of EDM's coefficients: c_skip x_t is the posterior mean of x0 for
// data of variance s^2, and c_out the posterior standard deviation). F is
//   frames (B, N, D) --Linear--> tokens (B, N, W)
//     + noise-level embedding per frame: t --sinusoid--Linear-SiLU-Linear--> (B, N, W)
//     + sinusoidal position of the frame in the window
//   --> pre-norm encoder layers (LayerNorm, attention, residual; LayerNorm, GELU MLP, residual;
//       dropout on both branches) --> LayerNorm --> Linear (zero at initialisation) --> (B, N, D).
//
// The noise level may differ per frame (t of shape (B, N)): a window with a clean past and a
// noisier future (diffusion forcing) uses the same network as a uniformly noised one.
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

// The preconditioning coefficients for steps t (any shape, int64): each (t.sizes()..., 1)
// float32, ready to broadcast over a frame's features.
struct Preconditioning {
  at::Tensor c_in, c_skip, c_out;
};

class Denoiser {
 public:
  explicit Denoiser(const DenoiserConfig& config);
  ~Denoiser();
  Denoiser(Denoiser&&) noexcept;
  Denoiser& operator=(Denoiser&&) noexcept;

  // x_t (B, N, D) float, N <= config.frames; t (B,) or (B, N) int64 in [0, T): one noise level
  // per window, or one per frame. Returns x0 (B, N, D).
  at::Tensor forward(const at::Tensor& x_t, const at::Tensor& t) const;
  // The network alone: F (B, N, D) for the preconditioned input, as forward() uses it (the
  // training loss is on F, EDM's unit-variance target).
  at::Tensor network(const at::Tensor& x_t, const at::Tensor& t) const;
  Preconditioning preconditioning(const at::Tensor& t) const;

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
