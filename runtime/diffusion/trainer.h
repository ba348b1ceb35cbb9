// Training the denoiser: one step draws t and noise, predicts x0 and takes an AdamW step on
// reconstruction (MSE of normalised features) plus whatever body-aware terms the caller adds
// (fusion-train adds geometry and foot skating); the diffusion module knows nothing of bodies.
//
// A checkpoint is one file (LibTorch archive) with the weights, the optimiser state, the step,
// the denoiser config, the training options, the normalisation statistics, the random
// generator's state and free-form metadata (JSON text): resuming from it gives bit-identical
// next steps. Single-threaded use.
#pragma once

#include <ATen/core/Tensor.h>

#include <functional>
#include <memory>
#include <string>

#include "core/status.h"
#include "diffusion/config.h"
#include "diffusion/denoiser.h"
#include "diffusion/schedule.h"

namespace fusion::diffusion {

struct TrainOptions {
  double learning_rate = 1e-4;
  double weight_decay = 0.01;
  int batch = 32;
  uint64_t seed = 1;
  double reconstruction_weight = 1;

  std::string to_json() const;
  static Result<TrainOptions> from_json(const std::string& text, const std::string& what);
};

// Extra loss terms from predicted and true clean windows (both normalised, (B, N, D)); each a
// scalar tensor, already weighted, named for the loss log.
using ExtraLosses = std::function<std::vector<std::pair<std::string, at::Tensor>>(
    const at::Tensor& predicted_x0, const at::Tensor& true_x0)>;

struct StepLosses {
  double total = 0;
  std::vector<std::pair<std::string, double>> terms;  // "reconstruction", then the extras
};

// A trained prior as the runtime uses it: the denoiser (evaluation mode) and its statistics.
struct Prior {
  std::unique_ptr<Denoiser> denoiser;
  at::Tensor mean, std;  // (D,) float32 normalisation statistics
  int64_t step = 0;
  std::string metadata_json;
};
// Loads the prior from a checkpoint; errors name the file and what is wrong with it.
Result<Prior> load_prior(const std::string& path);

class Trainer {
 public:
  Trainer(const DenoiserConfig& config, const TrainOptions& options, at::Tensor mean,
          at::Tensor std, ExtraLosses extra = nullptr);
  ~Trainer();
  Trainer(Trainer&&) noexcept;
  Trainer& operator=(Trainer&&) noexcept;

  // One optimisation step on a batch of normalised clean windows (B, N, D).
  StepLosses step(const at::Tensor& x0);
  // Losses without a step, with noise and t drawn from `seed` (the same every call), dropout
  // off: comparable across the run.
  StepLosses evaluate(const at::Tensor& x0, uint64_t seed) const;

  int64_t steps_done() const { return step_; }
  const Denoiser& model() const { return *model_; }
  const TrainOptions& options() const { return options_; }
  const at::Tensor& mean() const { return mean_; }
  const at::Tensor& std() const { return std_; }

  // Saves everything needed to resume; the write goes to a temporary file first, so a
  // checkpoint is never half-written.
  Status save(const std::string& path, const std::string& metadata_json) const;
  static Result<Trainer> resume(const std::string& path, ExtraLosses extra = nullptr);

 private:
  StepLosses losses(const at::Tensor& x0, const at::Tensor& t, const at::Tensor& noise,
                    at::Tensor* total) const;

  struct Optimizer;
  DenoiserConfig config_;
  TrainOptions options_;
  NoiseSchedule schedule_;
  std::unique_ptr<Denoiser> model_;
  std::unique_ptr<Optimizer> optimizer_;
  at::Tensor mean_, std_;
  ExtraLosses extra_;
  int64_t step_ = 0;
};

}  // namespace fusion::diffusion
