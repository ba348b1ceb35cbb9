// fusion-train: trains the FUSION denoiser on a prepared dataset (fusion-data prepare).
//
//   fusion-train --data DIR --config NAME|FILE --steps N --out FILE [--resume FILE]
//                [--batch B] [--lr LR] [--seed S] [--val-every N] [--save-every N]
//                [--warmup N] [--decay-steps N] [--frame-noise F] [--precision fp32|bf16]
//                [--export FILE] [--crop-frames N] [--crop-share P] [--restart-schedule]
//                [--min-level T] [--device cpu|cuda]
//
// Writes FILE (checkpoint), FILE.csv (losses), FILE.svg (their plot) and FILE.recon.csv (the
// reconstruction curve of the averaged weights at each validation: keypoint error of x0
// predicted from validation windows noised to t = 0, 50, ..., 250 and 275). SIGINT / SIGTERM save a
// checkpoint and stop; --resume continues exactly where a checkpoint stopped (with
// --restart-schedule, under a new warm-up and cosine from there: --lr, --warmup, --decay-steps,
// and --min-level, training only noise levels T and up from there).
// The log says "plateau" when the validation loss has not improved by 0.5% for 5,000 steps (the
// checkpoint's metadata keeps the best and its step). --export writes the inference file (the
// averaged weights, no optimiser state) at every checkpoint. --device cuda runs the steps on a GPU
// (a build against a LibTorch with CUDA: tools/device/train.sh); its checkpoints are the CPU's, so
// a run resumes on either.
#include <torch/torch.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "body/body_model.h"
#include "body/kinematics_torch.h"
#include "core/flags.h"
#include "core/strings.h"
#include "data/dataset.h"
#include "diffusion/config.h"
#include "diffusion/denoiser.h"
#include "diffusion/trainer.h"
#include "loss_plot.h"
#include "motion/features.h"
#include "motion/losses.h"
#include "motion/metrics.h"
#include "motion/normalization.h"

namespace fs = std::filesystem;
using namespace fusion;

namespace {

constexpr const char* kSynopsis[] = {"--data DIR --config NAME|FILE --steps N --out FILE [flags]",
                                     "--data DIR --resume FILE --steps N --out FILE [flags]",
                                     "--data DIR --init PRIOR --steps N --out FILE [flags]"};
constexpr Flag kFlags[] = {
    {"--data", "DIR", "a prepared dataset (fusion-data prepare)", true},
    {"--config", "NAME|FILE", "paper, stream, tiny or a JSON denoiser config (unless --resume)"},
    {"--steps", "N", "train up to this step", true},
    {"--out", "FILE", "the checkpoint (with FILE.csv, FILE.svg, FILE.recon.csv)", true},
    {"--resume", "FILE", "go on from this checkpoint, with its options"},
    {"--init", "PRIOR",
     "a new run from a prior's averaged weights, statistics, step and options (an exported "
     "file), a fresh optimiser, the flags' schedule"},
    {"--grow-layers", "N",
     "with --init: N more encoder layers after the prior's, each handing its input on unchanged "
     "at the start"},
    {"--restart-schedule", nullptr,
     "with --resume: a new warm-up and cosine from the checkpoint's step"},
    {"--batch", "B", "windows a step"},
    {"--lr", "LR", "peak learning rate"},
    {"--seed", "S", "of the data order and the noise"},
    {"--val-every", "N", "steps between validations"},
    {"--save-every", "N", "steps between checkpoints"},
    {"--warmup", "N", "learning-rate warm-up steps"},
    {"--decay-steps", "N", "cosine decay over this many steps"},
    {"--frame-noise", "F", "share of each batch noised per frame (0-1)"},
    {"--precision", "fp32|bf16", "of the forward and backward pass"},
    {"--export", "FILE", "the inference file (averaged weights) at each save"},
    {"--crop-frames", "N", "a share of the steps train on sub-windows of N frames"},
    {"--crop-share", "P", "that share of the steps (0-1; default 0.5)"},
    {"--min-level", "T", "train only noise levels T and up (on a resume: with --restart-schedule)"},
    {"--device", "cpu|cuda", "where the steps run (cuda: a CUDA LibTorch); files are the same"},
    {"--skip-error", "S",
     "a skip path for the nearly clean levels, F's error S (on a resume: with --restart-schedule)"},
    {"--rescale-root", "K",
     "the pelvis's place normalised by its spread / K from here (a resume with "
     "--restart-schedule; once per branch)"},
};
constexpr int kValidationWindows = 128;
constexpr int kMaxGrownLayers = 16;  // --grow-layers: more would be a new network
constexpr int kCurveWindows = 32;    // of the validation batch, for the reconstruction curve
constexpr int kCurveLevels[] = {0, 50, 100, 150, 200, 250, 275};  // 275: the stream's level
constexpr int64_t kPlateauSteps = 5000;  // without a 0.5% gain on the best validation loss
constexpr int kLogEvery = 10;

std::atomic<bool> g_stop{false};
void on_signal(int) { g_stop = true; }

// A batch of windows by index, as a (B, N, D) float tensor.
at::Tensor gather(const data::Dataset& dataset, const data::Dataset::Split& split,
                  const at::Tensor& indices) {
  std::vector<at::Tensor> rows;
  const auto* idx = indices.data_ptr<int64_t>();
  for (int64_t i = 0; i < indices.numel(); ++i) {
    rows.push_back(torch::from_blob(const_cast<float*>(dataset.window(split, idx[i])),
                                    {dataset.frames(), dataset.feature_dim()}));
  }
  return torch::stack(rows);  // copies out of the mapping
}

std::string format_duration(double seconds) {
  const long s = static_cast<long>(seconds);
  return s >= 3600 ? cat(s / 3600, "h", (s % 3600) / 60, "m") : cat(s / 60, "m", s % 60, "s");
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Rows of a log CSV that survive a resume (step <= the checkpoint's).
std::vector<std::string> kept_rows(const std::string& csv, int64_t up_to_step) {
  std::vector<std::string> rows;
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    if (std::strtoll(line.c_str(), nullptr, 10) <= up_to_step) rows.push_back(line);
  }
  return rows;
}

// A CSV file with its header and, on a resume, the earlier runs' rows up to the checkpoint's step.
std::ofstream open_csv(const std::string& path, const char* header, bool resumed, int64_t step) {
  const std::vector<std::string> kept =
      resumed ? kept_rows(path, step) : std::vector<std::string>{};
  std::ofstream csv(path, std::ios::trunc);
  csv << header << "\n";
  for (const auto& row : kept) csv << row << "\n";
  csv.flush();  // a run stopped before its first row keeps the rows it resumed
  return csv;
}

// The loss log and the reconstruction curve.
struct Logs {
  std::ofstream loss;   // FILE.csv
  std::ofstream curve;  // FILE.recon.csv
};

Logs open_logs(const std::string& out, bool resumed, int64_t step) {
  Logs logs;
  logs.loss = open_csv(out + ".csv",
                       "step,seconds,loss,reconstruction,geometry,foot,val_loss,val_reconstruction",
                       resumed, step);
  logs.curve =
      open_csv(out + ".recon.csv", "step,t,mpjpe_cm,body_mpjpe_cm,root_relative_cm,last_frame_cm",
               resumed, step);
  return logs;
}

void write_plot(const std::string& csv, const std::string& svg, const std::string& title) {
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);
  tools::LossSeries train{"train loss", "#2f6fd0", {}}, val{"validation loss", "#d0402f", {}};
  tools::LossSeries geometry{"train geometry", "#7a7a7a", {}}, foot{"train foot", "#3aa655", {}};
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream s(line);
    for (std::string cell; std::getline(s, cell, ',');) f.push_back(cell);
    if (f.size() < 6) continue;
    f.resize(8);  // empty validation cells at the end of a row
    const double step = std::stod(f[0]);
    if (!f[2].empty()) train.points.emplace_back(step, std::stod(f[2]));
    if (!f[4].empty()) geometry.points.emplace_back(step, std::stod(f[4]));
    if (!f[5].empty()) foot.points.emplace_back(step, std::stod(f[5]));
    if (!f[6].empty()) val.points.emplace_back(step, std::stod(f[6]));
  }
  std::ofstream(svg) << tools::loss_plot_svg({train, val, geometry, foot}, title);
}

// The run's own flags; the trainer's options are in its checkpoint.
struct RunOptions {
  std::string data;         // --data: the prepared dataset
  std::string out;          // --out: the checkpoint, with FILE.csv, FILE.svg, FILE.recon.csv
  std::string resume;       // --resume: the checkpoint to go on from; empty: a fresh run
  std::string export_path;  // --export: the inference file at each save; empty: none
  int steps = 0;            // --steps: train up to this step
  int val_every = 250;      // --val-every: steps between validations
  int save_every = 250;     // --save-every: steps between checkpoints
  // --crop-frames, --crop-share: a share of the steps train on sub-windows of this many frames,
  // each canonical at its own first frame (motion::crop_windows), at a random offset: the
  // streaming window's length (a window trained only at 120 frames reconstructs its first 40
  // frames alone about 30% worse than inside the whole window). 0: every step on whole windows.
  // Kept in the checkpoint's metadata; a resume without the flags goes on with them.
  int crop_frames = 0;
  double crop_share = 0.5;
  torch::Device device = torch::kCPU;  // --device
};

Result<RunOptions> run_options(const Flags& a) {
  RunOptions o;
  FUSION_ASSIGN_OR_RETURN(o.steps, a.positive("--steps", o.steps));
  FUSION_ASSIGN_OR_RETURN(o.val_every, a.positive("--val-every", o.val_every));
  FUSION_ASSIGN_OR_RETURN(o.save_every, a.positive("--save-every", o.save_every));
  o.data = a.get("--data");
  o.out = a.get("--out");
  o.resume = a.get("--resume");
  o.export_path = a.get("--export");
  const std::string device = a.get("--device", "cpu");
  if (device == "cuda") {
    if (!torch::cuda::is_available())
      return Status::error(ErrorCode::kFailedPrecondition,
                           "--device cuda: this build's LibTorch sees no CUDA device (build "
                           "against a CUDA LibTorch on a GPU machine: tools/device/train.sh)");
    o.device = torch::kCUDA;
  } else if (device != "cpu") {
    return Status::error(ErrorCode::kInvalidArgument,
                         cat("--device '", device, "': expected cpu or cuda"));
  }
  if (a.has("--crop-frames")) {
    FUSION_ASSIGN_OR_RETURN(o.crop_frames, a.positive("--crop-frames", 0));
  }
  if (a.has("--crop-share")) {
    FUSION_ASSIGN_OR_RETURN(o.crop_share, a.number("--crop-share", o.crop_share));
    if (!(o.crop_share >= 0) || o.crop_share > 1)
      return Status::error(ErrorCode::kInvalidArgument,
                           cat("--crop-share ", o.crop_share, ": expected a number in [0, 1]"));
  }
  return o;
}

// The trainer's normalisation statistics, (D,) float each.
struct Normalization {
  at::Tensor mean, std_dev;
  at::Tensor normalize(const at::Tensor& x) const { return (x - mean) / std_dev; }
  at::Tensor denormalize(const at::Tensor& x) const { return x * std_dev + mean; }
  c10::Device device() const { return mean.device(); }  // the trainer's
};

// Geometry and foot skating on the default body, weights 1 (the paper's 1/1/1). The terms read
// `norm` at each step: the caller fills it once the trainer that holds them exists.
diffusion::ExtraLosses body_losses(const body::TorchBody& torch_body, const Normalization& norm) {
  return [&torch_body, &norm](const at::Tensor& predicted, const at::Tensor& truth) {
    const motion::GeometryTerms g =
        motion::geometry_terms(torch_body, norm.denormalize(predicted), norm.denormalize(truth));
    return std::vector<std::pair<std::string, at::Tensor>>{{"geometry", g.geometry},
                                                           {"foot", g.foot_skating}};
  };
}

// Plateau detection: the best validation loss (fixed batch and noise) and its step; a plateau
// is kPlateauSteps without a 0.5% improvement on it.
struct Plateau {
  double best_loss = std::numeric_limits<double>::infinity();
  int64_t best_step = 0;

  // Takes the validation loss at `step`, and says on stderr when the run is on a plateau.
  void update(int64_t step, double loss) {
    if (loss < best_loss * (1 - 0.005)) {
      best_loss = loss;
      best_step = step;
    } else if (step - best_step >= kPlateauSteps) {
      std::fprintf(stderr,
                   "plateau: the validation loss has not improved on %.4f (step %lld) for %lld "
                   "steps\n",
                   best_loss, static_cast<long long>(best_step),
                   static_cast<long long>(step - best_step));
    }
  }

  // The best loss, its step and whether `step` is on a plateau, once there has been a validation.
  void write_metadata(nlohmann::json& m, int64_t step) const {
    if (!std::isfinite(best_loss)) return;
    m["best_val_loss"] = best_loss;
    m["best_val_step"] = best_step;
    m["plateau"] = step - best_step >= kPlateauSteps;
  }
};

// What a checkpoint's metadata carries into the run that resumes it.
struct History {
  double previous_seconds = 0;  // wall time of the runs before this one
  Plateau plateau;
  int crop_frames = 0;  // the run's sub-windows (RunOptions), when it had them
  double crop_share = 0.5;
};

History history_of(const std::string& metadata_json) {
  History h;
  const auto meta = nlohmann::json::parse(metadata_json, nullptr, false);
  if (meta.is_object() && meta.contains("wall_seconds"))
    h.previous_seconds = meta["wall_seconds"].get<double>();
  if (meta.is_object() && meta.contains("best_val_loss")) {
    h.plateau.best_loss = meta["best_val_loss"].get<double>();
    h.plateau.best_step = meta["best_val_step"].get<int64_t>();
  }
  if (meta.is_object() && meta.contains("crop_frames")) {
    h.crop_frames = meta["crop_frames"].get<int>();
    h.crop_share = meta["crop_share"].get<double>();
  }
  return h;
}

Result<History> read_history(const std::string& path) {
  FUSION_ASSIGN_OR_RETURN(const diffusion::Prior prior, diffusion::load_prior(path));
  return history_of(prior.metadata_json);
}

// A trainer ready for its next step, with the history it continues (empty for a fresh one).
struct Started {
  diffusion::Trainer trainer;
  History history;
};

// --min-level: a whole level in [0, T), or `fallback` when absent.
Result<int> min_level(const Flags& a, int fallback) {
  FUSION_ASSIGN_OR_RETURN(const double level, a.number("--min-level", fallback));
  if (level != std::floor(level) || level >= diffusion::kDiffusionSteps)
    return Status::error(
        ErrorCode::kInvalidArgument,
        cat("--min-level ", a.get("--min-level"), ": expected a whole level below ",
            diffusion::kDiffusionSteps, ", the schedule's steps"));
  return static_cast<int>(level);
}

// The options of a new run: `options` (TrainOptions' defaults, or a prior's), replaced by the
// flags given.
Result<diffusion::TrainOptions> train_options(const Flags& a,
                                              diffusion::TrainOptions options = {}) {
  FUSION_ASSIGN_OR_RETURN(options.batch, a.positive("--batch", options.batch));
  FUSION_ASSIGN_OR_RETURN(const int seed, a.positive("--seed", static_cast<int>(options.seed)));
  options.seed = static_cast<uint64_t>(seed);
  FUSION_ASSIGN_OR_RETURN(options.learning_rate, a.positive_number("--lr", options.learning_rate));
  FUSION_ASSIGN_OR_RETURN(options.warmup_steps, a.positive("--warmup", options.warmup_steps));
  FUSION_ASSIGN_OR_RETURN(options.decay_steps, a.positive("--decay-steps", options.decay_steps));
  FUSION_ASSIGN_OR_RETURN(options.min_level, min_level(a, options.min_level));
  if (a.has("--frame-noise")) {
    char* end = nullptr;
    const std::string text = a.get("--frame-noise");
    options.frame_noise = std::strtod(text.c_str(), &end);
    if (end == text.c_str() || *end != 0 || !(options.frame_noise >= 0) || options.frame_noise > 1)
      return Status::error(ErrorCode::kInvalidArgument,
                           cat("--frame-noise '", text, "': expected a number in [0, 1]"));
  }
  const std::string precision = a.get("--precision", options.bf16 ? "bf16" : "fp32");
  if (precision != "fp32" && precision != "bf16")
    return Status::error(ErrorCode::kInvalidArgument,
                         cat("--precision '", precision, "': expected fp32 or bf16"));
  options.bf16 = precision == "bf16";
  return options;
}

// --skip-error: F's assumed error in (0, 1], normalised units.
Result<double> skip_error(const Flags& a) {
  FUSION_ASSIGN_OR_RETURN(const double s, a.positive_number("--skip-error", 0.1));
  if (s > 1)
    return Status::error(ErrorCode::kInvalidArgument,
                         cat("--skip-error ", a.get("--skip-error"), ": expected at most 1"));
  return s;
}

// A new trainer: the --config denoiser on the dataset's normalisation, with the flags' options.
Result<Started> fresh_trainer(const Flags& a, const data::Dataset& dataset,
                              const diffusion::ExtraLosses& extra) {
  if (a.has("--rescale-root"))
    return Status::error(ErrorCode::kInvalidArgument,
                         "--rescale-root: only a branch of a trained run (--resume with "
                         "--restart-schedule); a fresh run's statistics are its dataset's");
  FUSION_ASSIGN_OR_RETURN(diffusion::DenoiserConfig config,
                          diffusion::denoiser_config(a.get("--config")));
  if (a.has("--skip-error")) {
    FUSION_ASSIGN_OR_RETURN(config.skip_error, skip_error(a));
  }
  FUSION_ASSIGN_OR_RETURN(
      const motion::Normalizer normalizer,
      motion::Normalizer::load(dataset.normalization_path(), dataset.feature_dim()));
  FUSION_ASSIGN_OR_RETURN(const diffusion::TrainOptions options, train_options(a));
  torch::manual_seed(options.seed);  // the initial weights, the data order and the noise
  return Started{diffusion::Trainer(config, options, normalizer.mean(), normalizer.std(), extra),
                 {}};
}

// A new run from the --init prior: its weights as the trained and the averaged ones, its
// statistics (which its weights were trained on, whatever the dataset's), its step and its
// training options, which the flags replace where given; a fresh optimiser, whose schedule
// (--lr, --warmup, --decay-steps) counts from the prior's step.
Result<Started> initialised_trainer(const Flags& a, const diffusion::ExtraLosses& extra) {
  for (const char* refused : {"--config", "--restart-schedule", "--rescale-root", "--skip-error"}) {
    if (a.has(refused))
      return Status::error(ErrorCode::kInvalidArgument,
                           cat(refused, ": not with --init (the prior brings its network)"));
  }
  const std::string path = a.get("--init");
  FUSION_ASSIGN_OR_RETURN(diffusion::Prior prior, diffusion::load_prior(path));
  FUSION_ASSIGN_OR_RETURN(
      diffusion::TrainOptions kept,
      diffusion::TrainOptions::from_json(prior.options_json, path + ": train_options"));
  FUSION_ASSIGN_OR_RETURN(const diffusion::TrainOptions options, train_options(a, kept));
  torch::manual_seed(
      options.seed);  // the new layers' weights, if any, the data order and the noise
  if (a.has("--grow-layers")) {
    // More depth for a prior whose curve has stopped falling: the same function at the start.
    FUSION_ASSIGN_OR_RETURN(const int grown, a.positive("--grow-layers", 1));
    if (grown > kMaxGrownLayers)
      return Status::error(ErrorCode::kInvalidArgument,
                           cat("--grow-layers ", grown, ": expected at most ", kMaxGrownLayers));
    const int layers = prior.denoiser->config().layers;
    prior.denoiser =
        std::make_unique<diffusion::Denoiser>(diffusion::deepened(*prior.denoiser, grown));
    std::fprintf(stderr, "fusion-train: %d encoder layers, %d of them new\n", layers + grown,
                 grown);
  }
  std::fprintf(stderr,
               "fusion-train: a new run from %s at step %lld: peak %.3g after %d warm-up steps, "
               "cosine to step %lld, batch %d\n",
               path.c_str(), static_cast<long long>(prior.step), options.learning_rate,
               options.warmup_steps, static_cast<long long>(prior.step + options.decay_steps),
               options.batch);
  // The prior's sub-windows (unless the flags give others); a new run's own clock and plateau.
  const History was = history_of(prior.metadata_json);
  History history;
  history.crop_frames = was.crop_frames;
  history.crop_share = was.crop_share;
  return Started{diffusion::Trainer::from_prior(prior, options, extra), history};
}

// The --resume checkpoint's trainer, which keeps its options: flags that would change them are
// ignored with a warning, except that --restart-schedule takes --lr, --warmup and --decay-steps
// for a new warm-up and cosine from the checkpoint's step (a warm restart), and --min-level for
// the noise levels trained from then on (a branch for the levels a stream is solved at).
Result<Started> resumed_trainer(const Flags& a, const diffusion::ExtraLosses& extra) {
  const std::string path = a.get("--resume");
  const bool restart = a.has("--restart-schedule");
  for (const char* ignored :
       {"--config", "--batch", "--lr", "--seed", "--warmup", "--decay-steps", "--frame-noise",
        "--precision", "--min-level", "--skip-error", "--rescale-root"}) {
    const std::string_view flag = ignored;
    if (restart && (flag == "--lr" || flag == "--warmup" || flag == "--decay-steps" ||
                    flag == "--min-level" || flag == "--skip-error" || flag == "--rescale-root"))
      continue;
    if (a.has(ignored))
      std::fprintf(stderr, "fusion-train: %s ignored: a resumed run keeps its checkpoint's\n",
                   ignored);
  }
  // The metadata first: loading builds a model, which draws from the generator that resume()
  // restores.
  FUSION_ASSIGN_OR_RETURN(const History history, read_history(path));
  FUSION_ASSIGN_OR_RETURN(diffusion::Trainer trainer, diffusion::Trainer::resume(path, extra));
  std::fprintf(stderr, "fusion-train: resumed %s at step %lld\n", path.c_str(),
               static_cast<long long>(trainer.steps_done()));
  if (restart) {
    // The checkpoint's peak and lengths unless the flags give new ones.
    const diffusion::TrainOptions& kept = trainer.options();
    FUSION_ASSIGN_OR_RETURN(const double lr, a.positive_number("--lr", kept.learning_rate));
    FUSION_ASSIGN_OR_RETURN(const int warmup, a.positive("--warmup", kept.warmup_steps));
    FUSION_ASSIGN_OR_RETURN(const int decay, a.positive("--decay-steps", kept.decay_steps));
    FUSION_ASSIGN_OR_RETURN(const int lowest, min_level(a, kept.min_level));
    trainer.restart_schedule(lr, warmup, decay, lowest);
    if (a.has("--skip-error")) {
      FUSION_ASSIGN_OR_RETURN(const double s, skip_error(a));
      trainer.set_skip_error(s);
      std::fprintf(stderr, "fusion-train: a skip path with F's error %.3g from here\n", s);
    }
    if (a.has("--rescale-root")) {
      // The pelvis's place in the window's canonical frame (the joint positions' entry 0): its
      // spread is the window's travel, so at a given level its noise is metres' worth where the
      // rest of the body's is centimetres'; a finer scale keeps the root path more of its signal.
      FUSION_ASSIGN_OR_RETURN(const double k, a.positive_number("--rescale-root", 1));
      at::Tensor factor = torch::ones({trainer.mean().size(0)});
      factor.slice(0, motion::kJointPositions, motion::kJointPositions + 3).fill_(k);
      trainer.rescale_features(factor);
      std::fprintf(stderr,
                   "fusion-train: the pelvis's place normalised by its spread / %.3g from here\n",
                   k);
    }
    std::fprintf(stderr,
                 "fusion-train: schedule restarted at step %lld: peak %.3g after %d warm-up "
                 "steps, cosine to step %lld, noise levels %d and up\n",
                 static_cast<long long>(trainer.steps_done()), lr, warmup,
                 static_cast<long long>(trainer.steps_done() + decay), lowest);
  }
  return Started{std::move(trainer), history};
}

Status check_fits(const diffusion::DenoiserConfig& config, const data::Dataset& dataset) {
  if (config.feature_dim == dataset.feature_dim() && config.frames >= dataset.frames())
    return ok_status();
  return Status::error(
      ErrorCode::kInvalidArgument,
      cat("config '", config.name, "' takes ", config.frames, " frames of ", config.feature_dim,
          " features; the dataset has ", dataset.frames(), " of ", dataset.feature_dim()));
}

// A fixed validation batch: the first windows, spread over the split; (V, N, D) normalised,
// undefined when the split is empty.
at::Tensor validation_batch(const data::Dataset& dataset, const data::Dataset::Split& split,
                            const Normalization& norm) {
  if (split.windows == 0) return {};
  const int64_t n = std::min<int64_t>(kValidationWindows, split.windows);
  const auto idx = torch::linspace(0, static_cast<double>(split.windows - 1), n).to(torch::kLong);
  return norm.normalize(gather(dataset, split, idx).to(norm.device()));
}

// Training losses summed over the steps since the last row of the loss log.
struct LossWindow {
  double total = 0;
  std::map<std::string, double> terms;  // by name: "reconstruction", "geometry", "foot"
  int count = 0;

  void add(const diffusion::StepLosses& l) {
    total += l.total;
    for (const auto& [name, v] : l.terms) terms[name] += v;
    ++count;
  }
  double mean() const { return total / count; }
  double mean(const std::string& term) const {
    const auto it = terms.find(term);
    return (it == terms.end() ? 0.0 : it->second) / count;
  }
  void clear() { *this = {}; }
};

// What the training loop reads and never changes.
struct LoopInputs {
  const RunOptions& options;
  const data::Dataset& dataset;
  const data::Dataset::Split& train_split;
  const data::Dataset::Split& val_split;
  const body::TorchBody& torch_body;
  const Normalization& norm;
  at::Tensor val_batch;  // (V, N, D) normalised; undefined without validation windows
  // The training split's partial windows with at least crop_frames frames of motion (indices
  // into train_split.partial): a sub-window step draws from them beside the full windows.
  std::vector<int64_t> croppable = {};
  // On a GPU, the whole training split (full and partial windows) copied there once, (W, N, D)
  // raw: a batch is an index_select there rather than a copy out of the mapping and across the
  // bus each step. Undefined on the CPU.
  at::Tensor resident = {};
};

// The raw training windows `idx` (B,) as (B, N, D) on the trainer's device.
at::Tensor training_windows(const LoopInputs& in, const at::Tensor& idx) {
  if (in.resident.defined()) return in.resident.index_select(0, idx.to(in.resident.device()));
  return gather(in.dataset, in.train_split, idx).to(in.norm.device());
}

// What the training loop writes.
struct LoopState {
  diffusion::Trainer& trainer;
  History& history;
  Logs logs;
  std::chrono::steady_clock::time_point t0 = std::chrono::steady_clock::now();
  int64_t first_step = trainer.steps_done();  // of this run
  LossWindow window = {};
  std::optional<diffusion::StepLosses> last_val = std::nullopt;  // the latest validation's
};

// A sub-window step's batch: windows drawn from the full ones and the croppable partial ones
// alike, each cropped at a random offset within its frames of motion.
at::Tensor cropped_batch(const LoopInputs& in, int64_t batch) {
  torch::NoGradGuard no_grad;
  const data::Dataset::Split& split = in.train_split;
  const int64_t crop = in.options.crop_frames;
  const auto pool = split.windows + static_cast<int64_t>(in.croppable.size());
  const at::Tensor draw = torch::randint(pool, {batch}, torch::kLong);
  const at::Tensor where = torch::rand({batch}, torch::kDouble);
  at::Tensor idx = torch::empty({batch}, torch::kLong);
  at::Tensor offsets = torch::empty({batch}, torch::kLong);
  const auto* d = draw.data_ptr<int64_t>();
  const auto* u = where.data_ptr<double>();
  auto* to_window = idx.data_ptr<int64_t>();
  auto* to_offset = offsets.data_ptr<int64_t>();
  for (int64_t b = 0; b < batch; ++b) {
    int64_t window = d[b], first = 0, frames = in.dataset.frames();
    if (window >= split.windows) {
      const int64_t p = in.croppable[static_cast<size_t>(window - split.windows)];
      window = split.windows + p;
      first = split.partial[static_cast<size_t>(p)].first;
      frames = split.partial[static_cast<size_t>(p)].count;
    }
    to_window[b] = window;
    to_offset[b] = first + static_cast<int64_t>(u[b] * static_cast<double>(frames - crop + 1));
  }
  return motion::crop_windows(in.torch_body, training_windows(in, idx),
                              offsets.to(in.norm.device()), crop);
}

// One optimisation step on a random batch; an error once the loss is no longer finite.
Result<diffusion::StepLosses> train_step(const LoopInputs& in, diffusion::Trainer& trainer) {
  const RunOptions& o = in.options;
  const int64_t size = trainer.options().batch;
  at::Tensor windows;
  if (o.crop_frames > 0 && o.crop_frames < in.dataset.frames() &&
      torch::rand({1}).item<double>() < o.crop_share) {
    windows = cropped_batch(in, size);
  } else {
    // Full windows only: a partial one's held frames are not motion.
    const at::Tensor idx = torch::randint(in.train_split.windows, {size}, torch::kLong);
    windows = training_windows(in, idx);
  }
  const at::Tensor batch = in.norm.normalize(windows);
  const diffusion::StepLosses l = trainer.step(batch);
  if (!std::isfinite(l.total)) {
    return Status::error(
        ErrorCode::kInternal,
        cat("loss is not finite at step ", trainer.steps_done(), "; the last checkpoint is kept"));
  }
  return l;
}

// The reconstruction curve: the averaged model's x0 from noised validation windows.
void log_curve(const LoopInputs& in, LoopState& st, int64_t step) {
  // Spread over the validation batch (itself spread over the split). Its first quarter, which the
  // curve took until step 25,668, is the split's first categories by name: people raising one
  // hand, who stand, and whose windows reconstruct two to three times better than the rest.
  const int64_t stride = std::max<int64_t>(1, in.val_batch.size(0) / kCurveWindows);
  const at::Tensor clean = in.val_batch.slice(0, 0, stride * kCurveWindows, stride);
  std::string line;
  for (const int t : kCurveLevels) {
    const at::Tensor predicted = st.trainer.reconstruct(clean, t, 777);
    const motion::ReconstructionErrors e = motion::reconstruction_errors(
        in.torch_body, in.norm.denormalize(predicted), in.norm.denormalize(clean));
    st.logs.curve << step << "," << t << "," << e.mpjpe_cm << "," << e.body_mpjpe_cm << ","
                  << e.root_relative_cm << "," << e.last_frame_cm << "\n";
    line += cat(" t", t, " ", static_cast<int>(std::lround(e.mpjpe_cm * 10)) / 10.0);
  }
  st.logs.curve.flush();
  std::fprintf(stderr, "reconstruction MPJPE (cm):%s\n", line.c_str());
}

// The validation losses, the reconstruction curve and the plateau check at `step`.
void validate(const LoopInputs& in, LoopState& st, int64_t step) {
  st.last_val = st.trainer.evaluate(in.val_batch, 12345);
  log_curve(in, st, step);
  st.history.plateau.update(step, st.last_val->total);
}

// A row of the loss log and a progress line, over the steps since the last; `validated`: this
// step's validation goes in the row.
void log_progress(const LoopInputs& in, LoopState& st, int64_t step, bool validated) {
  const int steps = in.options.steps;
  const std::string val_cells =
      validated ? cat(st.last_val->total, ",", st.last_val->terms[0].second) : ",";
  const LossWindow& w = st.window;
  const double rate = (step - st.first_step) / std::max(seconds_since(st.t0), 1e-9);
  st.logs.loss << step << "," << st.history.previous_seconds + seconds_since(st.t0) << ","
               << w.mean() << "," << w.mean("reconstruction") << "," << w.mean("geometry") << ","
               << w.mean("foot") << "," << val_cells << "\n";
  st.logs.loss.flush();
  std::fprintf(stderr,
               "step %lld/%d  %.2f steps/s  loss %.4f (rec %.4f geo %.5f foot %.6f)%s  ETA %s\n",
               static_cast<long long>(step), steps, rate, w.mean(), w.mean("reconstruction"),
               w.mean("geometry"), w.mean("foot"),
               st.last_val ? cat("  val ", st.last_val->total).c_str() : "",
               format_duration((steps - step) / std::max(rate, 1e-9)).c_str());
  st.window.clear();
}

// The checkpoint's metadata (JSON text): the data, the run so far and its latest losses.
std::string metadata(const LoopInputs& in, const LoopState& st) {
  const int64_t step = st.trainer.steps_done();
  nlohmann::json m = {{"data", in.options.data},
                      {"train_windows", in.train_split.windows},
                      {"partial_windows", in.croppable.size()},
                      {"window_frames", in.dataset.frames()},
                      {"val_windows", in.val_split.windows},
                      {"steps", step},
                      {"wall_seconds", st.history.previous_seconds + seconds_since(st.t0)},
                      {"threads", torch::get_num_threads()},
                      {"device", in.norm.device().str()},
                      {"crop_frames", in.options.crop_frames},
                      {"crop_share", in.options.crop_share}};
  if (st.window.count > 0) m["last_train_loss"] = st.window.mean();
  if (st.last_val) m["last_val_loss"] = st.last_val->total;
  st.history.plateau.write_metadata(m, step);
  return m.dump();
}

// The checkpoint, the inference file (with --export) and the loss plot.
Status checkpoint(const LoopInputs& in, const LoopState& st) {
  const std::string& out = in.options.out;
  FUSION_RETURN_IF_ERROR(st.trainer.save(out, metadata(in, st)));
  if (!in.options.export_path.empty())
    FUSION_RETURN_IF_ERROR(st.trainer.export_prior(in.options.export_path, metadata(in, st)));
  write_plot(out + ".csv", out + ".svg",
             cat("fusion-train ", st.trainer.model().config().name, ": ",
                 fs::path(out).filename().string()));
  return ok_status();
}

// Steps up to --steps or a signal: validating, logging and saving on their schedules, and saving
// once more at the end.
Status train(const LoopInputs& in, LoopState& st) {
  const RunOptions& o = in.options;
  while (st.trainer.steps_done() < o.steps && !g_stop) {
    FUSION_ASSIGN_OR_RETURN(const diffusion::StepLosses losses, train_step(in, st.trainer));
    st.window.add(losses);
    const int64_t s = st.trainer.steps_done();
    const bool validated = in.val_batch.defined() && (s % o.val_every == 0 || s == o.steps);
    if (validated) validate(in, st, s);
    if (s % kLogEvery == 0 || validated || s == o.steps) log_progress(in, st, s, validated);
    if (s % o.save_every == 0) FUSION_RETURN_IF_ERROR(checkpoint(in, st));
  }
  FUSION_RETURN_IF_ERROR(checkpoint(in, st));
  std::fprintf(stderr, "fusion-train: %s at step %lld (%s this run)\n", g_stop ? "stopped" : "done",
               static_cast<long long>(st.trainer.steps_done()),
               format_duration(seconds_since(st.t0)).c_str());
  return ok_status();
}

Status run(const Flags& a) {
  // The dataset and the run's own flags.
  FUSION_ASSIGN_OR_RETURN(const data::Dataset dataset, data::Dataset::open(a.get("--data")));
  FUSION_ASSIGN_OR_RETURN(const data::Dataset::Split* train_split, dataset.split("train"));
  FUSION_ASSIGN_OR_RETURN(const data::Dataset::Split* val_split, dataset.split("val"));
  if (train_split->windows == 0)
    return Status::error(ErrorCode::kFailedPrecondition,
                         cat(a.get("--data"), ": no training windows"));
  FUSION_ASSIGN_OR_RETURN(RunOptions options, run_options(a));
  // Sub-windows shorter than the dataset's windows: checked before a trainer is built, and again
  // below for the length a resumed run inherits.
  auto check_crop = [&](int frames) -> Status {
    if (frames == 0 || (frames >= 2 && frames < dataset.frames())) return ok_status();
    return Status::error(ErrorCode::kInvalidArgument,
                         cat("--crop-frames ", frames, ": not in [2, ", dataset.frames() - 1,
                             "] (the dataset's windows have ", dataset.frames(), " frames)"));
  };
  FUSION_RETURN_IF_ERROR(check_crop(options.crop_frames));

  // The body-aware loss terms, on the trainer's normalisation once it is built.
  const auto body = body::BodyModel::default_body();
  const body::TorchBody torch_body(*body, c10::kFloat, options.device);
  Normalization norm;
  const diffusion::ExtraLosses extra = body_losses(torch_body, norm);

  // A fresh trainer, one from a prior, or the checkpoint's with the history its metadata carries.
  if (a.has("--grow-layers") && !a.has("--init"))
    return Status::error(ErrorCode::kInvalidArgument,
                         "--grow-layers: only with --init (a new run from a prior)");
  if (a.has("--init") && !options.resume.empty())
    return Status::error(ErrorCode::kInvalidArgument,
                         "--init and --resume: one or the other (a new run, or the same run on)");
  FUSION_ASSIGN_OR_RETURN(Started started, !options.resume.empty() ? resumed_trainer(a, extra)
                                           : a.has("--init")       ? initialised_trainer(a, extra)
                                                             : fresh_trainer(a, dataset, extra));
  diffusion::Trainer& trainer = started.trainer;
  if ((!options.resume.empty() || a.has("--init")) && !a.has("--crop-frames")) {
    options.crop_frames = started.history.crop_frames;
    if (!a.has("--crop-share")) options.crop_share = started.history.crop_share;
    FUSION_RETURN_IF_ERROR(check_crop(options.crop_frames));
  }
  if (options.crop_frames > 0)
    std::fprintf(stderr, "fusion-train: %.0f%% of the steps on sub-windows of %d frames\n",
                 100 * options.crop_share, options.crop_frames);
  trainer.to(options.device);
  norm = {trainer.mean(), trainer.std()};
  const auto& config = trainer.model().config();
  FUSION_RETURN_IF_ERROR(check_fits(config, dataset));
  std::fprintf(
      stderr, "fusion-train: config %s, %lld parameters, %lld training windows, %lld validation\n",
      config.name.c_str(), static_cast<long long>(trainer.model().parameter_count()),
      static_cast<long long>(train_split->windows), static_cast<long long>(val_split->windows));
  if (config.skip_error > 0)
    std::fprintf(stderr, "fusion-train: the skip path, F's error %.3g\n", config.skip_error);

  // The fixed validation batch, and the logs with the rows a resume keeps.
  const at::Tensor val_batch = validation_batch(dataset, *val_split, norm);
  Logs logs = open_logs(options.out, !options.resume.empty(), trainer.steps_done());

  // Training until --steps or SIGINT / SIGTERM, which save a checkpoint and stop.
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  LoopInputs in{options, dataset, *train_split, *val_split, torch_body, norm, val_batch};
  if (!options.device.is_cpu()) {
    const int64_t all = train_split->windows + static_cast<int64_t>(train_split->partial.size());
    in.resident = torch::from_blob(const_cast<float*>(train_split->data),
                                   {all, dataset.frames(), dataset.feature_dim()})
                      .to(options.device);
    std::fprintf(stderr, "fusion-train: %lld training windows on %s (%.2f GB)\n",
                 static_cast<long long>(all), options.device.str().c_str(),
                 static_cast<double>(in.resident.nbytes()) / 1e9);
  }
  for (size_t i = 0; i < train_split->partial.size(); ++i)
    if (options.crop_frames > 0 && train_split->partial[i].count >= options.crop_frames)
      in.croppable.push_back(static_cast<int64_t>(i));
  if (!train_split->partial.empty())
    std::fprintf(stderr,
                 "fusion-train: %zu of %zu partial training windows (short clips that move) train "
                 "as sub-windows\n",
                 in.croppable.size(), train_split->partial.size());
  LoopState st{trainer, started.history, std::move(logs)};
  return train(in, st);
}

}  // namespace

int main(int argc, char** argv) {
  return run_tool("fusion-train", kSynopsis, kFlags, argc, argv, [](const Flags& a) -> Status {
    if (!a.has("--config") && !a.has("--resume") && !a.has("--init"))
      return Status::error(ErrorCode::kInvalidArgument,
                           "--config is required unless --resume or --init is given");
    return run(a);
  });
}
