// Training the denoiser. One step draws noise levels and noise, predicts x0 and takes an AdamW
// step on reconstruction plus whatever body-aware terms the caller adds (fusion-train adds
// geometry and foot skating); the diffusion module knows nothing of bodies.
//
//  - Reconstruction: the squared x0 error per frame, weighted by 1 + min(SNR_t, snr_weight_cap)
//    (EDM's weighting, capped as min-SNR weighting caps it).
//  - Noise levels: one per window, or (for a share `frame_noise` of the batch) one per frame,
//    half of those drawn independently and half as a ramp that rises toward the window's end
//    (the shapes a streaming window holds: a clean past, a noisy future).
//  - Learning rate: linear warm-up, then cosine decay to `final_lr_fraction` of the peak at
//    `decay_steps`, constant after, all counted from `schedule_start` (0 unless a resumed run
//    restarted its schedule: Trainer::restart_schedule).
//  - An exponential moving average of the weights (decay min(ema_decay, (1 + n) / (10 + n))
//    after n steps) is what evaluate(), the reconstruction curve and load_prior() use.
//  - `bf16`: the forward and backward passes under LibTorch's autocast (bf16 matrix products),
//    FP32 master weights, optimiser and loss.
//  - Device: the CPU unless to() moves the trainer to a GPU (a LibTorch built with CUDA). The
//    levels and the data order come from the CPU's generator either way; on a GPU the noise and
//    the dropout masks come from the device's generator, seeded each step from the CPU's, so a
//    GPU run is reproducible and resumes exactly there too, but draws other numbers than a CPU
//    run. A checkpoint is written for the CPU: a run moves between machines by its checkpoint.
//
// A checkpoint is one file (LibTorch archive) with the weights, their average, the optimiser
// state, the step, the denoiser config, the training options, the normalisation statistics, the
// random generator's state and free-form metadata (JSON text): resuming from it gives
// bit-identical next steps. export_prior() writes the inference file: the averaged weights
// alone. Single-threaded use.
#pragma once

#include <ATen/core/Tensor.h>
#include <c10/core/Device.h>

#include <functional>
#include <memory>
#include <string>

#include "core/status.h"
#include "diffusion/config.h"
#include "diffusion/denoiser.h"
#include "diffusion/schedule.h"

namespace fusion::diffusion {

struct TrainOptions {
  double learning_rate = 2e-4;  // peak, after the warm-up
  double weight_decay = 0.01;
  int batch = 32;
  uint64_t seed = 1;
  double reconstruction_weight = 1;
  int warmup_steps = 500;
  int decay_steps = 40000;          // the cosine reaches its floor here
  double final_lr_fraction = 0.05;  // of the peak
  int64_t schedule_start = 0;       // the step the warm-up and the cosine count from
  double ema_decay = 0.999;
  double frame_noise = 0.5;   // share of each batch noised per frame
  double snr_weight_cap = 5;  // reconstruction weight 1 + min(SNR_t, cap)
  // Training noise levels are drawn from [min_level, T): a branch that trains only the levels
  // a streaming window is solved at (0: every level).
  int min_level = 0;
  bool bf16 = false;

  // The learning rate at the run's step `step` (0-based).
  double learning_rate_at(int64_t step) const;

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
// A trained denoiser for inference: its parameters take no gradient (DNO's gradients flow to
// the noise alone), set once by freeze(); load_prior() freezes what it loads.
struct Prior {
  std::unique_ptr<Denoiser> denoiser;
  at::Tensor mean, std;  // (D,) float32 normalisation statistics
  int64_t step = 0;
  std::string options_json;  // the training options it was trained under (TrainOptions)
  std::string metadata_json;
  void freeze() const;
};
// Loads the prior from a checkpoint, frozen; errors name the file and what is wrong with it.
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
  // Losses of the averaged model without a step, with noise and t drawn from `seed` (the same
  // every call), one level per window, dropout off: comparable across the run.
  StepLosses evaluate(const at::Tensor& x0, uint64_t seed) const;
  // The averaged model's x0 from x0 noised to step t with noise drawn from `seed`: (B, N, D).
  at::Tensor reconstruct(const at::Tensor& x0, int t, uint64_t seed) const;

  // The noise levels (batch, frames) a step draws for its windows (the header's mix).
  at::Tensor draw_levels(int64_t batch, int64_t frames) const;

  // Moves the weights, their average, the optimiser's state and the statistics to `device`;
  // step(), evaluate() and reconstruct() then take windows there.
  void to(c10::Device device);
  c10::Device device() const { return mean_.device(); }

  int64_t steps_done() const { return step_; }
  const Denoiser& model() const { return *model_; }
  // The exponential moving average of the weights (evaluation mode).
  const Denoiser& averaged_model() const { return *ema_; }
  const TrainOptions& options() const { return options_; }

  // A new warm-up and cosine from the current step, with this peak and these lengths (a warm
  // restart of a run whose learning rate sits at its floor), and the lowest training noise
  // level from then on. Saved with the checkpoint.
  void restart_schedule(double learning_rate, int warmup_steps, int decay_steps, int min_level);
  // Gives the trained and the averaged model the skip path with this error
  // (DenoiserConfig::skip_error), weights kept: a branch. Saved with the checkpoint's config.
  void set_skip_error(double s);
  // Feature d normalised by std_d / k_d from here (k: (D,) positive; a branch): the statistics,
  // the trained and the averaged model (Denoiser::rescale_features: the same function of the
  // motion) and AdamW's moments of the changed weights (to their new gradients' scale) change
  // together. The x0 loss then weighs feature d k_d^2 times as much, and the noise at a level
  // is 1 / k_d of what it was in the feature's own units.
  void rescale_features(const at::Tensor& k);
  const at::Tensor& mean() const { return mean_; }
  const at::Tensor& std() const { return std_; }

  // Saves everything needed to resume; the write goes to a temporary file first, so a
  // checkpoint is never half-written.
  Status save(const std::string& path, const std::string& metadata_json) const;
  static Result<Trainer> resume(const std::string& path, ExtraLosses extra = nullptr);
  // A new run from a trained prior: its averaged weights as both the trained and the averaged
  // ones, its statistics and its step, with a fresh optimiser under `options` (whose schedule
  // counts from the prior's step). A run that goes on from an exported file, where the
  // checkpoint with the optimiser's state does not travel.
  static Trainer from_prior(const Prior& prior, TrainOptions options, ExtraLosses extra = nullptr);
  // The inference file: config, statistics, step, metadata and the averaged weights; no
  // optimiser state (about a quarter of the checkpoint). load_prior() reads both kinds.
  Status export_prior(const std::string& path, const std::string& metadata_json) const;

 private:
  StepLosses losses(const Denoiser& model, const at::Tensor& x0, const at::Tensor& t,
                    const at::Tensor& noise, at::Tensor* total) const;
  void update_average();

  struct Optimizer;
  TrainOptions options_;
  NoiseSchedule schedule_;
  std::unique_ptr<Denoiser> model_;
  std::unique_ptr<Denoiser> ema_;
  std::unique_ptr<Optimizer> optimizer_;
  at::Tensor mean_, std_;
  ExtraLosses extra_;
  int64_t step_ = 0;
};

}  // namespace fusion::diffusion
