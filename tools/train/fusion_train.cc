// fusion-train: trains the FUSION denoiser on a prepared dataset (fusion-data prepare).
//
//   fusion-train --data DIR --config NAME|FILE --steps N --out FILE [--resume FILE]
//                [--batch B] [--lr LR] [--seed S] [--val-every N] [--save-every N]
//                [--warmup N] [--decay-steps N] [--frame-noise F] [--precision fp32|bf16]
//                [--export FILE]
//
// Writes FILE (checkpoint), FILE.csv (losses), FILE.svg (their plot) and FILE.recon.csv (the
// reconstruction curve of the averaged weights at each validation: keypoint error of x0
// predicted from validation windows noised to t = 0, 50, ..., 250). SIGINT / SIGTERM save a
// checkpoint and stop; --resume continues exactly where a checkpoint stopped. The log says
// "plateau" when the validation loss has not improved by 0.5% for 5,000 steps (the checkpoint's
// metadata keeps the best and its step). --export writes
// the inference file (the averaged weights, no optimiser state) at every checkpoint.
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
#include <sstream>
#include <string>
#include <vector>

#include "body/body_model.h"
#include "body/kinematics_torch.h"
#include "core/flags.h"
#include "core/strings.h"
#include "data/dataset.h"
#include "diffusion/config.h"
#include "diffusion/trainer.h"
#include "loss_plot.h"
#include "motion/losses.h"
#include "motion/metrics.h"
#include "motion/normalization.h"

namespace fs = std::filesystem;
using namespace fusion;

namespace {

constexpr const char* kSynopsis[] = {"--data DIR --config NAME|FILE --steps N --out FILE [flags]",
                                     "--data DIR --resume FILE --steps N --out FILE [flags]"};
constexpr Flag kFlags[] = {
    {"--data", "DIR", "a prepared dataset (fusion-data prepare)", true},
    {"--config", "NAME|FILE", "paper, stream, tiny or a JSON denoiser config (unless --resume)"},
    {"--steps", "N", "train up to this step", true},
    {"--out", "FILE", "the checkpoint (with FILE.csv, FILE.svg, FILE.recon.csv)", true},
    {"--resume", "FILE", "go on from this checkpoint, with its options"},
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
};
constexpr int kValidationWindows = 128;
constexpr int kCurveWindows = 32;
constexpr int64_t kPlateauSteps = 5000;  // of the validation batch, for the reconstruction curve
constexpr int kCurveLevels[] = {0, 50, 100, 150, 200, 250};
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

// Rows of the loss CSV that survive a resume (step <= the checkpoint's).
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

Status run(const Flags& a) {
  FUSION_ASSIGN_OR_RETURN(const data::Dataset dataset, data::Dataset::open(a.get("--data")));
  FUSION_ASSIGN_OR_RETURN(const data::Dataset::Split* train_split, dataset.split("train"));
  FUSION_ASSIGN_OR_RETURN(const data::Dataset::Split* val_split, dataset.split("val"));
  if (train_split->windows == 0)
    return Status::error(ErrorCode::kFailedPrecondition,
                         cat(a.get("--data"), ": no training windows"));
  FUSION_ASSIGN_OR_RETURN(const int steps, a.positive("--steps", 0));
  FUSION_ASSIGN_OR_RETURN(const int val_every, a.positive("--val-every", 250));
  FUSION_ASSIGN_OR_RETURN(const int save_every, a.positive("--save-every", 250));
  const std::string out = a.get("--out");

  // Geometry and foot skating on the default body, weights 1 (the paper's 1/1/1).
  const auto body = body::BodyModel::default_body();
  const body::TorchBody torch_body(*body);
  at::Tensor mean, std_dev;
  auto extra = [&](const at::Tensor& predicted, const at::Tensor& truth) {
    const motion::GeometryTerms g =
        motion::geometry_terms(torch_body, predicted * std_dev + mean, truth * std_dev + mean);
    return std::vector<std::pair<std::string, at::Tensor>>{{"geometry", g.geometry},
                                                           {"foot", g.foot_skating}};
  };

  std::unique_ptr<diffusion::Trainer> trainer;
  double previous_seconds = 0;
  // Plateau detection: the best validation loss (fixed batch and noise) and its step; a
  // plateau is kPlateauSteps without a 0.5% improvement on it.
  double best_val = std::numeric_limits<double>::infinity();
  int64_t best_val_step = 0;
  if (!a.get("--resume").empty()) {
    for (const char* ignored : {"--config", "--batch", "--lr", "--seed", "--warmup",
                                "--decay-steps", "--frame-noise", "--precision"})
      if (!a.get(ignored).empty())
        std::fprintf(stderr, "fusion-train: %s ignored: a resumed run keeps its checkpoint's\n",
                     ignored);
    {
      // The metadata first: loading builds a model, which draws from the generator that
      // resume() restores.
      FUSION_ASSIGN_OR_RETURN(const diffusion::Prior prior,
                              diffusion::load_prior(a.get("--resume")));
      const auto meta = nlohmann::json::parse(prior.metadata_json, nullptr, false);
      if (meta.is_object() && meta.contains("wall_seconds"))
        previous_seconds = meta["wall_seconds"].get<double>();
      if (meta.is_object() && meta.contains("best_val_loss")) {
        best_val = meta["best_val_loss"].get<double>();
        best_val_step = meta["best_val_step"].get<int64_t>();
      }
    }
    FUSION_ASSIGN_OR_RETURN(diffusion::Trainer t,
                            diffusion::Trainer::resume(a.get("--resume"), extra));
    trainer = std::make_unique<diffusion::Trainer>(std::move(t));
    std::fprintf(stderr, "fusion-train: resumed %s at step %lld\n", a.get("--resume").c_str(),
                 static_cast<long long>(trainer->steps_done()));
  } else {
    FUSION_ASSIGN_OR_RETURN(const diffusion::DenoiserConfig config,
                            diffusion::denoiser_config(a.get("--config")));
    FUSION_ASSIGN_OR_RETURN(
        const motion::Normalizer normalizer,
        motion::Normalizer::load(dataset.normalization_path(), dataset.feature_dim()));
    diffusion::TrainOptions options;
    FUSION_ASSIGN_OR_RETURN(const int batch, a.positive("--batch", options.batch));
    FUSION_ASSIGN_OR_RETURN(const int seed, a.positive("--seed", static_cast<int>(options.seed)));
    options.batch = static_cast<int>(batch);
    options.seed = static_cast<uint64_t>(seed);
    FUSION_ASSIGN_OR_RETURN(options.learning_rate,
                            a.positive_number("--lr", options.learning_rate));
    FUSION_ASSIGN_OR_RETURN(options.warmup_steps, a.positive("--warmup", options.warmup_steps));
    FUSION_ASSIGN_OR_RETURN(options.decay_steps, a.positive("--decay-steps", options.decay_steps));
    if (a.has("--frame-noise")) {
      char* end = nullptr;
      const std::string text = a.get("--frame-noise");
      options.frame_noise = std::strtod(text.c_str(), &end);
      if (end == text.c_str() || *end != 0 || !(options.frame_noise >= 0) ||
          options.frame_noise > 1)
        return Status::error(ErrorCode::kInvalidArgument,
                             cat("--frame-noise '", text, "': expected a number in [0, 1]"));
    }
    const std::string precision = a.get("--precision", "fp32");
    if (precision != "fp32" && precision != "bf16")
      return Status::error(ErrorCode::kInvalidArgument,
                           cat("--precision '", precision, "': expected fp32 or bf16"));
    options.bf16 = precision == "bf16";
    torch::manual_seed(options.seed);
    trainer = std::make_unique<diffusion::Trainer>(config, options, normalizer.mean(),
                                                   normalizer.std(), extra);
  }
  mean = trainer->mean();
  std_dev = trainer->std();
  const auto& config = trainer->model().config();
  if (config.feature_dim != dataset.feature_dim() || config.frames < dataset.frames()) {
    return Status::error(
        ErrorCode::kInvalidArgument,
        cat("config '", config.name, "' takes ", config.frames, " frames of ", config.feature_dim,
            " features; the dataset has ", dataset.frames(), " of ", dataset.feature_dim()));
  }
  std::fprintf(
      stderr, "fusion-train: config %s, %lld parameters, %lld training windows, %lld validation\n",
      config.name.c_str(), static_cast<long long>(trainer->model().parameter_count()),
      static_cast<long long>(train_split->windows), static_cast<long long>(val_split->windows));

  // A fixed validation batch: the first windows, spread over the split.
  at::Tensor val_batch;
  if (val_split->windows > 0) {
    const int64_t n = std::min<int64_t>(kValidationWindows, val_split->windows);
    const auto idx =
        torch::linspace(0, static_cast<double>(val_split->windows - 1), n).to(torch::kLong);
    val_batch = (gather(dataset, *val_split, idx) - mean) / std_dev;
  }

  const std::string csv = out + ".csv";
  const std::vector<std::string> kept = a.get("--resume").empty()
                                            ? std::vector<std::string>{}
                                            : kept_rows(csv, trainer->steps_done());
  std::ofstream log(csv, std::ios::trunc);
  log << "step,seconds,loss,reconstruction,geometry,foot,val_loss,val_reconstruction\n";
  for (const auto& row : kept) log << row << "\n";
  log.flush();

  // The reconstruction curve: the averaged model's x0 from noised validation windows.
  const std::string curve_csv = out + ".recon.csv";
  const std::vector<std::string> curve_kept = a.get("--resume").empty()
                                                  ? std::vector<std::string>{}
                                                  : kept_rows(curve_csv, trainer->steps_done());
  std::ofstream curve_log(curve_csv, std::ios::trunc);
  curve_log << "step,t,mpjpe_cm,body_mpjpe_cm,root_relative_cm,last_frame_cm\n";
  for (const auto& row : curve_kept) curve_log << row << "\n";
  curve_log.flush();  // a run stopped before its first validation keeps the curve it resumed
  auto log_curve = [&](int64_t s) {
    const at::Tensor clean = val_batch.slice(0, 0, kCurveWindows);
    std::string line;
    for (const int t : kCurveLevels) {
      const at::Tensor predicted = trainer->reconstruct(clean, t, 777);
      const motion::ReconstructionErrors e = motion::reconstruction_errors(
          torch_body, predicted * std_dev + mean, clean * std_dev + mean);
      curve_log << s << "," << t << "," << e.mpjpe_cm << "," << e.body_mpjpe_cm << ","
                << e.root_relative_cm << "," << e.last_frame_cm << "\n";
      line += cat(" t", t, " ", static_cast<int>(std::lround(e.mpjpe_cm * 10)) / 10.0);
    }
    curve_log.flush();
    std::fprintf(stderr, "reconstruction MPJPE (cm):%s\n", line.c_str());
  };

  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  const int64_t first = trainer->steps_done();
  std::map<std::string, double> window_sums;
  double window_total = 0;
  int window_count = 0;
  auto metadata = [&](const diffusion::StepLosses* val) {
    nlohmann::json m = {{"data", a.get("--data")},
                        {"train_windows", train_split->windows},
                        {"window_frames", dataset.frames()},
                        {"val_windows", val_split->windows},
                        {"steps", trainer->steps_done()},
                        {"wall_seconds", previous_seconds + elapsed()},
                        {"threads", torch::get_num_threads()}};
    if (window_count > 0) m["last_train_loss"] = window_total / window_count;
    if (val) m["last_val_loss"] = val->total;
    if (std::isfinite(best_val)) {
      m["best_val_loss"] = best_val;
      m["best_val_step"] = best_val_step;
      m["plateau"] = trainer->steps_done() - best_val_step >= kPlateauSteps;
    }
    return m.dump();
  };
  auto checkpoint = [&](const diffusion::StepLosses* val) -> Status {
    FUSION_RETURN_IF_ERROR(trainer->save(out, metadata(val)));
    if (!a.get("--export").empty())
      FUSION_RETURN_IF_ERROR(trainer->export_prior(a.get("--export"), metadata(val)));
    write_plot(csv, out + ".svg",
               cat("fusion-train ", config.name, ": ", fs::path(out).filename().string()));
    return ok_status();
  };

  diffusion::StepLosses last_val;
  bool have_val = false;
  while (trainer->steps_done() < steps && !g_stop) {
    const at::Tensor idx =
        torch::randint(train_split->windows, {trainer->options().batch}, torch::kLong);
    const at::Tensor batch = (gather(dataset, *train_split, idx) - mean) / std_dev;
    const diffusion::StepLosses l = trainer->step(batch);
    if (!std::isfinite(l.total)) {
      return Status::error(ErrorCode::kInternal,
                           cat("loss is not finite at step ", trainer->steps_done(),
                               "; the last checkpoint is kept"));
    }
    window_total += l.total;
    for (const auto& [name, v] : l.terms) window_sums[name] += v;
    ++window_count;
    const int64_t s = trainer->steps_done();
    std::string val_cells = ",";
    if (val_batch.defined() && (s % val_every == 0 || s == steps)) {
      last_val = trainer->evaluate(val_batch, 12345);
      have_val = true;
      val_cells = cat(last_val.total, ",", last_val.terms[0].second);
      log_curve(s);
      if (last_val.total < best_val * (1 - 0.005)) {
        best_val = last_val.total;
        best_val_step = s;
      } else if (s - best_val_step >= kPlateauSteps) {
        std::fprintf(stderr,
                     "plateau: the validation loss has not improved on %.4f (step %lld) for %lld "
                     "steps\n",
                     best_val, static_cast<long long>(best_val_step),
                     static_cast<long long>(s - best_val_step));
      }
    }
    if (s % kLogEvery == 0 || val_cells != "," || s == steps) {
      const double rate = (s - first) / std::max(elapsed(), 1e-9);
      log << s << "," << previous_seconds + elapsed() << "," << window_total / window_count << ","
          << window_sums["reconstruction"] / window_count << ","
          << window_sums["geometry"] / window_count << "," << window_sums["foot"] / window_count
          << "," << val_cells << "\n";
      log.flush();
      std::fprintf(
          stderr, "step %lld/%d  %.2f steps/s  loss %.4f (rec %.4f geo %.5f foot %.6f)%s  ETA %s\n",
          static_cast<long long>(s), steps, rate, window_total / window_count,
          window_sums["reconstruction"] / window_count, window_sums["geometry"] / window_count,
          window_sums["foot"] / window_count, have_val ? cat("  val ", last_val.total).c_str() : "",
          format_duration((steps - s) / std::max(rate, 1e-9)).c_str());
      window_sums.clear();
      window_total = 0;
      window_count = 0;
    }
    if (s % save_every == 0) FUSION_RETURN_IF_ERROR(checkpoint(have_val ? &last_val : nullptr));
  }
  FUSION_RETURN_IF_ERROR(checkpoint(have_val ? &last_val : nullptr));
  std::fprintf(stderr, "fusion-train: %s at step %lld (%s this run)\n", g_stop ? "stopped" : "done",
               static_cast<long long>(trainer->steps_done()), format_duration(elapsed()).c_str());
  return ok_status();
}

}  // namespace

int main(int argc, char** argv) {
  return run_tool("fusion-train", kSynopsis, kFlags, argc, argv, [](const Flags& a) -> Status {
    if (!a.has("--config") && !a.has("--resume"))
      return Status::error(ErrorCode::kInvalidArgument,
                           "--config is required unless --resume is given");
    return run(a);
  });
}
