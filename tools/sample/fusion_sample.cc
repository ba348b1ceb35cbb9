// fusion-sample: unconditional motions from a trained prior, and a quality report.
//
//   fusion-sample --model FILE --count N --ddim-steps K --out DIR [--seed S]
//                 [--data DIR] [--report FILE.json] [--curve DATA[,DATA...]]
//
// Writes DIR/sample_000.bvh (SMPL-X skeleton) and DIR/sample_000.npz (AMASS-style) per sample
// (with --out FILE.bvh: FILE_000.bvh and FILE_000.npz).
// With --data, the report sets the samples against the validation set's real motions: foot
// skating, position consistency, nearest training window, NaNs. With --curve, the report also
// holds the reconstruction curve on each dataset's test split (or --curve-split's; up to 128
// windows spread over it): the keypoint error of x0 predicted in one pass from the windows
// noised to t = 0, 50, ..., 250 and 275 (the stream's level), and from the streaming window's
// ramp (levels 50 on the older frames rising to 250 over the newest 30, design B of
// tools/replay/designs), on the whole window and on its last frame.
#include <ATen/CPUGeneratorImpl.h>
#include <torch/torch.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "body/body_model.h"
#include "body/kinematics_torch.h"
#include "core/flags.h"
#include "core/rotation.h"
#include "core/strings.h"
#include "data/amass.h"
#include "data/bvh_export.h"
#include "data/dataset.h"
#include "data/from_motion.h"
#include "diffusion/ddim.h"
#include "diffusion/trainer.h"
#include "motion/features.h"
#include "motion/metrics.h"

namespace fs = std::filesystem;
using namespace fusion;

namespace {

constexpr const char* kSynopsis[] = {
    "--model FILE --count N --ddim-steps K --out DIR|FILE.bvh [flags]"};
constexpr Flag kFlags[] = {
    {"--model", "FILE", "the prior (fusion-train --export)", true},
    {"--count", "N", "samples to draw", true},
    {"--ddim-steps", "K", "DDIM steps a sample", true},
    {"--out", "DIR|FILE.bvh", "where the samples go", true},
    {"--seed", "S", "of the noise"},
    {"--data", "DIR", "a prepared dataset: nearest training windows for the report"},
    {"--report", "FILE.json", "the sample report (skating, consistency, copies)"},
    {"--curve", "DATA[,DATA...]", "the reconstruction curve on these datasets' test windows"},
    {"--curve-split", "SPLIT", "the split the curve is on (default test; val to choose by)"},
    {"--curve-frames", "N", "the curve on each window's first N frames alone (the stream's 40)"},
};

constexpr int kCurveWindows = 128;
constexpr int kCurveLevels[] = {0, 50, 100, 150, 200, 250, 275};  // 275: the stream's level

// The reconstruction curve of `prior` on the `split` split (--curve-split; test by default) of
// the dataset in `dir`.
// crop > 0: on the first `crop` frames of each window, predicted from those frames alone (the
// streaming window's view; the features are canonical at frame 0, so the crop is a window of its
// own), beside the full window's prediction scored on the same frames (in context).
Result<nlohmann::json> reconstruction_curve(const diffusion::Prior& prior,
                                            const body::TorchBody& body, const std::string& dir,
                                            int64_t crop, const std::string& split) {
  FUSION_ASSIGN_OR_RETURN(const data::Dataset dataset, data::Dataset::open(dir));
  FUSION_ASSIGN_OR_RETURN(const data::Dataset::Split* test, dataset.split(split));
  if (test->windows == 0)
    return Status::error(ErrorCode::kInvalidArgument, cat("'", dir, "': no ", split, " windows"));
  const int64_t n = std::min<int64_t>(kCurveWindows, test->windows);
  const at::Tensor idx =
      torch::linspace(0, static_cast<double>(test->windows - 1), n).to(torch::kLong);
  if (crop != 0 && (crop < 2 || crop > dataset.frames()))
    return Status::error(ErrorCode::kInvalidArgument,
                         cat("--curve-frames ", crop, ": not in [2, ", dataset.frames(), "]"));
  const int64_t scored = crop > 0 ? crop : dataset.frames();
  const at::Tensor full_clean =
      torch::from_blob(const_cast<float*>(test->data),
                       {test->windows, dataset.frames(), dataset.feature_dim()})
          .index_select(0, idx);
  const at::Tensor clean = full_clean.slice(1, 0, scored);
  const at::Tensor full_x0 = (full_clean - prior.mean) / prior.std;
  const at::Tensor x0 = full_x0.slice(1, 0, scored);
  const diffusion::NoiseSchedule schedule;
  auto generator = at::make_generator<at::CPUGeneratorImpl>(777);
  const at::Tensor full_noise = torch::randn(full_x0.sizes(), generator, full_x0.options());
  const at::Tensor noise = full_noise.slice(1, 0, scored);
  nlohmann::json rows = nlohmann::json::array();
  // levels: (n) or (n, scored).
  auto measure = [&](const std::string& name, const at::Tensor& levels) {
    torch::NoGradGuard no_grad;
    const at::Tensor noised = schedule.add_noise(x0, noise, levels);
    const at::Tensor predicted = prior.denoiser->forward(noised, levels);
    const at::Tensor denormalised = predicted * prior.std + prior.mean;
    // The noised input's own estimate of x0, x_t / sqrt(abar): what a network that passed its
    // input through would give (the floor of the nearly clean levels for any skip path).
    at::Tensor root_abar =
        schedule.alpha_bar().index_select(0, levels.flatten()).sqrt().to(noised.scalar_type());
    root_abar = root_abar.view(levels.dim() == 1 ? std::vector<int64_t>{n, 1, 1}
                                                 : std::vector<int64_t>{n, scored, 1});
    const motion::ReconstructionErrors input =
        motion::reconstruction_errors(body, noised / root_abar * prior.std + prior.mean, clean);
    std::optional<motion::ReconstructionErrors> in_context;
    if (crop > 0) {
      // The rest of the window at the last frame's level.
      const at::Tensor full_levels =
          levels.dim() == 1
              ? levels
              : at::cat(
                    {levels,
                     levels.slice(1, scored - 1, scored).expand({n, dataset.frames() - scored})},
                    1);
      const at::Tensor whole =
          prior.denoiser->forward(schedule.add_noise(full_x0, full_noise, full_levels), full_levels)
              .slice(1, 0, scored);
      in_context = motion::reconstruction_errors(body, whole * prior.std + prior.mean, clean);
    }
    const motion::ReconstructionErrors e = motion::reconstruction_errors(body, denormalised, clean);
    // The same with the true root path (velocity, orientation, heading change and height): the
    // error of the pose alone, without what the integrated root adds.
    at::Tensor true_root = denormalised.clone();
    true_root.slice(-1, 0, motion::kLocalRotations)
        .copy_(clean.slice(-1, 0, motion::kLocalRotations));
    true_root.slice(-1, motion::kJointPositions, motion::kJointPositions + 3)
        .copy_(clean.slice(-1, motion::kJointPositions, motion::kJointPositions + 3));
    const motion::ReconstructionErrors pose = motion::reconstruction_errors(body, true_root, clean);
    // Mean squared error per feature block, in normalised units (1 = as far off as the data's
    // own spread).
    nlohmann::json blocks = nlohmann::json::object();
    const std::pair<const char*, std::pair<int, int>> kBlocks[] = {
        {"root_velocity", {motion::kRootVelocity, motion::kRootOrientation}},
        {"root_orientation", {motion::kRootOrientation, motion::kHeading}},
        {"heading", {motion::kHeading, motion::kLocalRotations}},
        {"local_rotations", {motion::kLocalRotations, motion::kJointPositions}},
        {"joint_positions", {motion::kJointPositions, motion::kContacts}},
        {"contacts", {motion::kContacts, motion::kFeatureDim}}};
    std::string block_text;
    for (const auto& [block, range] : kBlocks) {
      const double mse =
          (predicted - x0).slice(-1, range.first, range.second).pow(2).mean().item<double>();
      blocks[block] = mse;
      char value[32];
      std::snprintf(value, sizeof value, " %s %.3f", block, mse);
      block_text += value;
    }
    rows.push_back({{"t", name},
                    {"mpjpe_cm", e.mpjpe_cm},
                    {"body_mpjpe_cm", e.body_mpjpe_cm},
                    {"root_relative_cm", e.root_relative_cm},
                    {"last_frame_cm", e.last_frame_cm},
                    {"true_root_mpjpe_cm", pose.mpjpe_cm},
                    {"true_root_body_mpjpe_cm", pose.body_mpjpe_cm},
                    {"input_mpjpe_cm", input.mpjpe_cm},
                    {"block_mse", blocks}});
    std::printf(
        "  %-10s MPJPE %6.2f cm  body %6.2f  root-relative %6.2f  last frame %6.2f  "
        "true root %6.2f (body %6.2f)  the input's own %6.2f\n             normalised MSE:%s\n",
        name.c_str(), e.mpjpe_cm, e.body_mpjpe_cm, e.root_relative_cm, e.last_frame_cm,
        pose.mpjpe_cm, pose.body_mpjpe_cm, input.mpjpe_cm, block_text.c_str());
    if (in_context) {
      rows.back()["in_context_mpjpe_cm"] = in_context->mpjpe_cm;
      rows.back()["in_context_body_mpjpe_cm"] = in_context->body_mpjpe_cm;
      std::printf("  %-10s the same frames in the whole window: MPJPE %6.2f cm  body %6.2f\n",
                  name.c_str(), in_context->mpjpe_cm, in_context->body_mpjpe_cm);
    }
  };
  std::printf("reconstruction curve, %s (%lld %s windows, %lld frames)\n", dir.c_str(),
              static_cast<long long>(n), split.c_str(), static_cast<long long>(scored));
  for (const int t : kCurveLevels) measure(std::to_string(t), torch::full({n}, t, torch::kLong));
  const int64_t frames = scored, ramp = std::min<int64_t>(30, scored);
  const at::Tensor rise =
      ((torch::arange(frames, torch::kDouble) - static_cast<double>(frames - ramp) + 1) / ramp)
          .clamp(0, 1);
  measure("ramp", (50 + 200 * rise).round().to(torch::kLong).unsqueeze(0).expand({n, frames}));
  // How far the decoded keypoints move per unit step of the optimised noise (a random direction
  // of unit RMS per element, as Adam's first step of size lr is lr in every element; central
  // differences): from pure noise through K = 1 or 2 DDIM
  // steps, and from these windows warm-started at a uniform level or on the streaming ramp.
  nlohmann::json sensitivity = nlohmann::json::array();
  {
    torch::NoGradGuard no_grad;
    const int64_t m = std::min<int64_t>(16, n);
    const at::Tensor clean_m = x0.slice(0, 0, m), z = noise.slice(0, 0, m);
    at::Tensor u = torch::randn(z.sizes(), generator, z.options());
    u = u / u.flatten(1).pow(2).mean(1).sqrt().view({-1, 1, 1});
    auto keypoints = [&](const at::Tensor& f) {
      return motion::decode_canonical(body, f * prior.std + prior.mean).fk.positions;
    };
    auto measure_step = [&](const std::string& name,
                            const std::function<at::Tensor(at::Tensor)>& f) {
      const double eps = 0.01;
      const at::Tensor d = keypoints(f(z + eps * u)) - keypoints(f(z - eps * u));
      const double cm = 100 * d.norm(2, -1).mean().item<double>() / (2 * eps);
      sensitivity.push_back({{"start", name}, {"cm_per_unit_step", cm}});
      std::printf("  sensitivity %-22s %8.3f cm per unit step of the noise\n", name.c_str(), cm);
    };
    for (const int k : {1, 2})
      measure_step(cat("x_T, K = ", k), [&](const at::Tensor& x) {
        return diffusion::ddim_sample(*prior.denoiser, schedule, x, {k, false});
      });
    auto warm = [&](const at::Tensor& levels) {
      return [&, levels](const at::Tensor& x) {
        return prior.denoiser->forward(schedule.add_noise(clean_m, x, levels), levels);
      };
    };
    for (const int t : {150, 200, 250})
      measure_step(cat("warm start at ", t), warm(torch::full({m, frames}, t, torch::kLong)));
    measure_step("warm start, ramp",
                 warm((50 + 200 * rise).round().to(torch::kLong).unsqueeze(0).expand({m, frames})));
  }
  return nlohmann::json{{"data", dir},      {"split", split}, {"windows", n},
                        {"frames", scored}, {"rows", rows},   {"sensitivity", sensitivity}};
}

data::Sequence to_sequence(const motion::Decoded& d, int64_t b, const std::string& name) {
  return data::sequence_of(d.motion, b, name);
}

// Per window (B, T, 508 denormalised) figures, averaged.
struct Figures {
  double skating = 0, consistency_m = 0, nearest_m = 0;
  int64_t nan_windows = 0, windows = 0;
  nlohmann::json to_json() const {
    return {{"windows", windows},
            {"foot_skating_ratio", skating},
            {"position_consistency_m", consistency_m},
            {"nearest_training_window_m", nearest_m},
            {"windows_with_nan", nan_windows}};
  }
};

// Joint positions of the feature block (relative to the pelvis, heading frame), flattened.
at::Tensor pose_block(const at::Tensor& features) {
  return features.slice(-1, motion::kJointPositions + 3, motion::kJointPositions + 165)
      .reshape({features.size(0), -1});
}

Figures figures(const body::TorchBody& body, const at::Tensor& windows,
                const at::Tensor* train_blocks) {
  torch::NoGradGuard no_grad;
  Figures f;
  f.windows = windows.size(0);
  const motion::Decoded d = motion::decode_canonical(body, windows);
  std::vector<int64_t> finite;
  for (int64_t b = 0; b < windows.size(0); ++b) {
    if (torch::isfinite(windows[b]).all().item<bool>()) {
      finite.push_back(b);
    } else {
      ++f.nan_windows;
    }
  }
  if (finite.empty()) return f;
  for (int64_t b : finite) {
    f.skating += motion::foot_skating_ratio(d.fk.positions[b]) / static_cast<double>(finite.size());
    f.consistency_m +=
        motion::position_consistency_m(body, windows[b]) / static_cast<double>(finite.size());
  }
  if (train_blocks != nullptr) {
    // Mean per-joint distance over the window to the closest training window (poses only: the
    // root path is left out).
    const at::Tensor q = pose_block(windows.index_select(0, torch::tensor(finite)));
    const int64_t per_window = windows.size(1) * 54;
    at::Tensor best = torch::full({q.size(0)}, 1e30, torch::kDouble);
    for (int64_t start = 0; start < train_blocks->size(0); start += 32) {
      const at::Tensor chunk = train_blocks->slice(0, start, start + 32);
      // Mean over frames and joints of the Euclidean joint distance.
      const at::Tensor dq =
          q.view({q.size(0), 1, per_window, 3}) - chunk.view({1, chunk.size(0), per_window, 3});
      const at::Tensor dist = dq.norm(2, -1).mean(-1).to(torch::kDouble);  // (B, chunk)
      best = torch::minimum(best, std::get<0>(dist.min(1)));
    }
    f.nearest_m = best.mean().item<double>();
  }
  return f;
}

Status run(const Flags& a) {
  FUSION_ASSIGN_OR_RETURN(const diffusion::Prior prior, diffusion::load_prior(a.get("--model")));
  FUSION_ASSIGN_OR_RETURN(const int count, a.positive("--count", 1));
  FUSION_ASSIGN_OR_RETURN(const int k, a.positive("--ddim-steps", 10));
  FUSION_ASSIGN_OR_RETURN(const int seed, a.positive("--seed", 1));
  if (k > diffusion::kDiffusionSteps)
    return Status::error(ErrorCode::kInvalidArgument,
                         cat("--ddim-steps: at most ", diffusion::kDiffusionSteps));
  // --out DIR writes DIR/sample_000.{bvh,npz}, ...; --out FILE.bvh (or .npz) writes
  // FILE_000.{bvh,npz}, ... next to it.
  std::string out = a.get("--out");
  std::string prefix = "sample_";
  const std::string ext = fs::path(out).extension().string();
  if (ext == ".bvh" || ext == ".npz") {
    prefix = fs::path(out).stem().string() + "_";
    out = fs::path(out).parent_path().empty() ? "." : fs::path(out).parent_path().string();
  }
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec) return Status::error(ErrorCode::kIoError, cat("'", out, "': ", ec.message()));

  const auto& config = prior.denoiser->config();
  torch::manual_seed(static_cast<uint64_t>(seed));
  torch::NoGradGuard no_grad;
  const diffusion::NoiseSchedule schedule;
  const auto t0 = std::chrono::steady_clock::now();
  // The window length the model was trained on (its checkpoint says), else the config's.
  const auto meta = nlohmann::json::parse(prior.metadata_json, nullptr, false);
  const int frames = meta.is_object() && meta.contains("window_frames")
                         ? meta["window_frames"].get<int>()
                         : config.frames;
  const at::Tensor noise = torch::randn({count, frames, config.feature_dim});
  const at::Tensor x0 = diffusion::ddim_sample(*prior.denoiser, schedule, noise, {k, false});
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const at::Tensor samples = x0 * prior.std + prior.mean;

  const auto model = body::BodyModel::default_body();
  const body::TorchBody body(*model);
  const motion::Decoded decoded = motion::decode_canonical(body, samples);
  for (int i = 0; i < count; ++i) {
    const std::string number = std::to_string(i);
    const std::string stem =
        (fs::path(out) /
         cat(prefix, std::string(3 - std::min<size_t>(3, number.size()), '0'), number))
            .string();
    const data::Sequence s = to_sequence(decoded, i, fs::path(stem).filename().string());
    FUSION_RETURN_IF_ERROR(data::write_smplx_bvh(s, *model, stem + ".bvh"));
    FUSION_RETURN_IF_ERROR(data::write_amass(s, stem + ".npz"));
  }
  std::printf("%d samples, %d DDIM steps, %.2f s; written to %s\n", count, k, seconds, out.c_str());

  nlohmann::json report = {{"model", a.get("--model")},
                           {"model_step", prior.step},
                           {"config", config.name},
                           {"ddim_steps", k},
                           {"seed", seed},
                           {"sampling_seconds", seconds}};
  at::Tensor train_blocks;
  const at::Tensor* train_ptr = nullptr;
  if (a.has("--data")) {
    FUSION_ASSIGN_OR_RETURN(const data::Dataset dataset, data::Dataset::open(a.get("--data")));
    FUSION_ASSIGN_OR_RETURN(const data::Dataset::Split* train, dataset.split("train"));
    FUSION_ASSIGN_OR_RETURN(const data::Dataset::Split* val, dataset.split("val"));
    const at::Tensor all_train = torch::from_blob(
        const_cast<float*>(train->data), {train->windows, dataset.frames(), dataset.feature_dim()});
    train_blocks = pose_block(all_train);  // reshape of a slice: already a copy
    train_ptr = &train_blocks;
    const int64_t n = std::min<int64_t>(count, val->windows);
    const at::Tensor idx =
        torch::linspace(0, static_cast<double>(val->windows - 1), n).to(torch::kLong);
    const at::Tensor all_val = torch::from_blob(
        const_cast<float*>(val->data), {val->windows, dataset.frames(), dataset.feature_dim()});
    const Figures real = figures(body, all_val.index_select(0, idx), train_ptr);
    report["validation_real"] = real.to_json();
  }
  const Figures gen = figures(body, samples, train_ptr);
  report["samples"] = gen.to_json();
  std::printf("%-28s %12s %12s\n", "", "samples", a.has("--data") ? "val (real)" : "");
  auto row = [&](const char* name, const char* key) {
    std::printf("%-28s %12.4f", name, report["samples"][key].get<double>());
    if (report.contains("validation_real"))
      std::printf(" %12.4f", report["validation_real"][key].get<double>());
    std::printf("\n");
  };
  row("foot skating ratio", "foot_skating_ratio");
  row("position consistency (m)", "position_consistency_m");
  if (train_ptr) row("nearest training window (m)", "nearest_training_window_m");
  std::printf("%-28s %12lld\n", "windows with NaN", static_cast<long long>(gen.nan_windows));
  if (a.has("--curve")) {
    report["reconstruction"] = nlohmann::json::array();
    int crop = 0;
    if (a.has("--curve-frames")) {
      FUSION_ASSIGN_OR_RETURN(crop, a.positive("--curve-frames", 0));
    }
    std::stringstream dirs(a.get("--curve"));
    for (std::string dir; std::getline(dirs, dir, ',');) {
      FUSION_ASSIGN_OR_RETURN(
          nlohmann::json curve,
          reconstruction_curve(prior, body, dir, crop, a.get("--curve-split", "test")));
      report["reconstruction"].push_back(std::move(curve));
    }
  }
  if (a.has("--report")) std::ofstream(a.get("--report")) << report.dump(2) << "\n";
  return ok_status();
}

}  // namespace

int main(int argc, char** argv) {
  return run_tool("fusion-sample", kSynopsis, kFlags, argc, argv, run);
}
