// The FUSION denoiser: a transformer encoder that predicts the clean motion x0 from a noisy
// window x_t and its diffusion step t (paper, figure 2; supplementary), directly, as MDM and the
// paper do: x0 = F(x_t, t).
//
// (An EDM-preconditioned form, x0 = c_skip x_t + c_out F, was tried and measured worse: at low
// and middle noise it must output the noise itself, 508 numbers per frame through a 256-wide
// network, and could not; its x0 error at t = 50 was the untrained posterior mean's, 0.067 per
// normalised feature. An x0 output only has to span the motion's own, lower-dimensional space.)
// A config may give F's x0 a skip path that only the nearly clean levels use
// (DenoiserConfig::skip_error): x0 = c_in x_t + (1 - c_in sqrt(abar)) F, F's estimate and the
// input's weighed by their variances, so a clean input comes back whole while F still predicts
// x0 wherever the noise is larger than its own error.
// F is
//   frames (B, N, D) --Linear--> tokens (B, N, W)
//     + noise-level embedding per frame: t --sinusoid--Linear-SiLU-Linear--> (B, N, W)
//     + sinusoidal position of the frame in the window
//   --> pre-norm encoder layers (LayerNorm, attention, residual; LayerNorm, GELU MLP, residual;
//       dropout on both branches) --> LayerNorm --> Linear (zero at initialisation, so an
//       untrained model predicts the data mean) --> (B, N, D).
//
// The noise level may differ per frame (t of shape (B, N)): a window with a clean past and a
// noisier future (diffusion forcing) uses the same network as a uniformly noised one.
//
// LibTorch stays out of this header (pimpl). A Denoiser is used by one thread at a time.
#pragma once

#include <ATen/core/Tensor.h>
#include <c10/core/Device.h>

#include <array>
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

  // x_t (B, N, D) float, N <= config.frames; t (B,) or (B, N) int64 in [0, T): one noise level
  // per window, or one per frame. Returns x0 (B, N, D).
  at::Tensor forward(const at::Tensor& x_t, const at::Tensor& t) const;

  const DenoiserConfig& config() const { return config_; }

  // Replaces the config's skip_error (a branch of a trained model: the weights stay).
  void set_skip_error(double s);
  // The same function of the unnormalised motion when feature d is normalised by std_d / k_d
  // instead of std_d (k: (D,) positive): the input projection's column d divided by k_d, the
  // output projection's row d and bias multiplied by it.
  void rescale_features(const at::Tensor& k);
  // The input projection's weight (width, D) and the output projection's weight (D, width) and
  // bias (D): what rescale_features() changes.
  std::array<at::Tensor, 3> feature_projections() const;
  std::vector<at::Tensor> parameters() const;
  int64_t parameter_count() const;
  // Moves the weights and buffers to `device` (in place: tensors that hold them, such as an
  // optimiser's, stay valid). forward() then takes inputs on that device.
  void to(c10::Device device);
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

// A deeper network that computes what `trained` computes: its weights, then `extra` more encoder
// layers after its last, each of whose two residual branches ends in an output projection that
// starts at zero (the attention's and the MLP's), so a new layer hands its input on unchanged
// until training moves it. The zeroed projections take a gradient at the first step; the new
// layers' other weights (a new network's initialisation, from the global generator) from the
// second, once the projections have moved. The config's name says how many layers were added.
Denoiser deepened(const Denoiser& trained, int extra);

}  // namespace fusion::diffusion
