#include "diffusion/trainer.h"

#include <ATen/autocast_mode.h>
#include <torch/torch.h>

#include <cmath>
#include <filesystem>
#include <functional>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <type_traits>

#include "core/strings.h"
#include "diffusion/autocast.h"

namespace fusion::diffusion {
namespace {

// 3: the x0-predicting pre-norm denoiser with per-frame noise levels and the averaged weights,
// on features that state the root's heading per frame. (2: EDM-preconditioned, on heading
// changes; its outputs mean something else, so it is refused.)
constexpr int kCheckpointVersion = 3;

Status corrupt(const std::string& path, const std::string& what) {
  return Status::error(ErrorCode::kParseError,
                       cat("'", path, "': not a readable fusion checkpoint (", what, ")"));
}

std::string read_string(torch::serialize::InputArchive& archive, const std::string& key) {
  c10::IValue v;
  archive.read(key, v);
  return v.toStringRef();
}

int64_t read_int(torch::serialize::InputArchive& archive, const std::string& key) {
  c10::IValue v;
  archive.read(key, v);
  return v.toInt();
}

// The model part of a checkpoint, shared by load_prior() and Trainer::resume().
struct Loaded {
  DenoiserConfig config;
  std::unique_ptr<Denoiser> model;
  at::Tensor mean, std;
  int64_t step = 0;
  std::string options_json, metadata_json;
};

// `prefix`: "model." for the trained weights, "ema." for their average.
Result<Loaded> load_model(torch::serialize::InputArchive& archive, const std::string& path,
                          const std::string& prefix = "model.") {
  Loaded out;
  try {
    const int64_t version = read_int(archive, "fusion_checkpoint_version");
    if (version != kCheckpointVersion) {
      return corrupt(path, cat("format version ", version, "; this build reads version ",
                               kCheckpointVersion, ": retrain or use the matching build"));
    }
    FUSION_ASSIGN_OR_RETURN(
        out.config, denoiser_config_from_json(read_string(archive, "config"), path + ": config"));
    out.model = std::make_unique<Denoiser>(out.config);
    std::vector<std::pair<std::string, at::Tensor>> state;
    for (const auto& [name, tensor] : out.model->named_state()) {
      at::Tensor value;
      archive.read(prefix + name, value);
      state.emplace_back(name, value);
    }
    FUSION_RETURN_IF_ERROR(out.model->load_state(state, path));
    archive.read("normalization.mean", out.mean);
    archive.read("normalization.std", out.std);
    out.step = read_int(archive, "step");
    out.options_json = read_string(archive, "train_options");
    out.metadata_json = read_string(archive, "metadata");
  } catch (const c10::Error& e) {
    return corrupt(path, e.what_without_backtrace());
  }
  if (out.mean.dim() != 1 || out.mean.size(0) != out.config.feature_dim ||
      !out.std.sizes().equals(out.mean.sizes())) {
    return corrupt(path, "normalisation statistics do not match the config's feature_dim");
  }
  return out;
}

Result<torch::serialize::InputArchive> open_archive(const std::string& path) {
  if (!std::filesystem::exists(path))
    return Status::error(ErrorCode::kNotFound, cat("'", path, "': no such checkpoint"));
  torch::serialize::InputArchive archive;
  try {
    archive.load_from(path, torch::Device(torch::kCPU));  // whatever device wrote it
  } catch (const c10::Error& e) {
    return corrupt(path, e.what_without_backtrace());
  }
  return archive;
}

bool has_tensor(torch::serialize::InputArchive& archive, const std::string& key) {
  at::Tensor ignored;
  return archive.try_read(key, ignored);
}

}  // namespace

double TrainOptions::learning_rate_at(int64_t step) const {
  const int64_t n = std::max<int64_t>(0, step - schedule_start);
  if (n < warmup_steps) return learning_rate * static_cast<double>(n + 1) / warmup_steps;
  const double span = std::max(1, decay_steps - warmup_steps);
  const double progress = std::min(1.0, static_cast<double>(n - warmup_steps) / span);
  const double floor = final_lr_fraction * learning_rate;
  return floor + (learning_rate - floor) * 0.5 * (1 + std::cos(M_PI * progress));
}

std::string TrainOptions::to_json() const {
  return nlohmann::json({{"learning_rate", learning_rate},
                         {"weight_decay", weight_decay},
                         {"batch", batch},
                         {"seed", seed},
                         {"reconstruction_weight", reconstruction_weight},
                         {"warmup_steps", warmup_steps},
                         {"decay_steps", decay_steps},
                         {"final_lr_fraction", final_lr_fraction},
                         {"schedule_start", schedule_start},
                         {"ema_decay", ema_decay},
                         {"frame_noise", frame_noise},
                         {"snr_weight_cap", snr_weight_cap},
                         {"min_level", min_level},
                         {"bf16", bf16}})
      .dump();
}

Result<TrainOptions> TrainOptions::from_json(const std::string& text, const std::string& what) {
  TrainOptions o;
  try {
    const auto j = nlohmann::json::parse(text);
    o.learning_rate = j.at("learning_rate").get<double>();
    o.weight_decay = j.at("weight_decay").get<double>();
    o.batch = j.at("batch").get<int>();
    o.seed = j.at("seed").get<uint64_t>();
    o.reconstruction_weight = j.at("reconstruction_weight").get<double>();
    o.warmup_steps = j.at("warmup_steps").get<int>();
    o.decay_steps = j.at("decay_steps").get<int>();
    o.final_lr_fraction = j.at("final_lr_fraction").get<double>();
    o.schedule_start = j.value("schedule_start", int64_t{0});  // absent before stop 32
    o.ema_decay = j.at("ema_decay").get<double>();
    o.frame_noise = j.at("frame_noise").get<double>();
    o.snr_weight_cap = j.at("snr_weight_cap").get<double>();
    o.min_level = j.value("min_level", 0);  // absent before stop 37
    o.bf16 = j.at("bf16").get<bool>();
  } catch (const nlohmann::json::exception& e) {
    return Status::error(ErrorCode::kParseError, cat(what, ": ", e.what()));
  }
  return o;
}

Result<Prior> load_prior(const std::string& path) {
  FUSION_ASSIGN_OR_RETURN(auto archive, open_archive(path));
  // A training checkpoint holds the average beside the weights; an exported prior only the
  // average, under "model.".
  std::string prefix = "model.";
  try {
    if (has_tensor(archive, "ema.input.weight")) prefix = "ema.";
  } catch (const c10::Error& e) {
    return corrupt(path, e.what_without_backtrace());
  }
  FUSION_ASSIGN_OR_RETURN(Loaded loaded, load_model(archive, path, prefix));
  Prior prior;
  prior.denoiser = std::move(loaded.model);
  prior.denoiser->train(false);
  prior.mean = loaded.mean;
  prior.std = loaded.std;
  prior.step = loaded.step;
  prior.options_json = loaded.options_json;
  prior.metadata_json = loaded.metadata_json;
  prior.freeze();
  return prior;
}

void Prior::freeze() const {
  for (auto& p : denoiser->parameters()) p.requires_grad_(false);
}

struct Trainer::Optimizer {
  explicit Optimizer(const Denoiser& model, const TrainOptions& o)
      : adam(model.parameters(),
             torch::optim::AdamWOptions(o.learning_rate).weight_decay(o.weight_decay)) {}
  torch::optim::AdamW adam;
};

Trainer::Trainer(const DenoiserConfig& config, const TrainOptions& options, at::Tensor mean,
                 at::Tensor std, ExtraLosses extra)
    : options_(options),
      model_(std::make_unique<Denoiser>(config)),
      ema_(std::make_unique<Denoiser>(config)),
      mean_(std::move(mean)),
      std_(std::move(std)),
      extra_(std::move(extra)) {
  FUSION_CHECK(ema_->load_state(model_->named_state(), "average").ok(), "average of the weights");
  optimizer_ = std::make_unique<Optimizer>(*model_, options_);
}

namespace {

// AdamW's moments moved to `device` (new tensors; the parameters they belong to are keyed by
// their TensorImpl, which a module's to() keeps).
void move_state(torch::optim::AdamW& adam, c10::Device device) {
  for (auto& [key, state] : adam.state()) {
    auto& s = static_cast<torch::optim::AdamWParamState&>(*state);
    s.exp_avg(s.exp_avg().to(device));
    s.exp_avg_sq(s.exp_avg_sq().to(device));
    if (s.max_exp_avg_sq().defined()) s.max_exp_avg_sq(s.max_exp_avg_sq().to(device));
  }
}

}  // namespace

void Trainer::to(c10::Device device) {
  model_->to(device);
  ema_->to(device);
  move_state(optimizer_->adam, device);
  mean_ = mean_.to(device);
  std_ = std_.to(device);
}

Trainer::~Trainer() = default;
Trainer::Trainer(Trainer&&) noexcept = default;
Trainer& Trainer::operator=(Trainer&&) noexcept = default;

StepLosses Trainer::losses(const Denoiser& model, const at::Tensor& x0, const at::Tensor& t,
                           const at::Tensor& noise, at::Tensor* total) const {
  const at::Tensor x_t = schedule_.add_noise(x0, noise, t);
  at::Tensor predicted;
  {
    // bf16 matrix products under autocast; the loss and everything after it in FP32.
    const bool autocast = options_.bf16 && model.is_training();
    const c10::DeviceType device = x0.device().type();
    set_autocast(device, autocast);
    set_autocast_dtype(device, at::kBFloat16);
    predicted = model.forward(x_t, t).to(torch::kFloat);
    set_autocast(device, false);
    if (autocast) at::autocast::clear_cache();
  }
  // Each frame's x0 error weighted by 1 + min(SNR_t, cap), SNR = abar / (1 - abar): EDM's
  // weighting 1 + SNR, capped as in min-SNR weighting so the nearly clean levels do not swamp
  // the rest.
  const at::Tensor levels = t.dim() == 1 ? t.unsqueeze(1).expand({x0.size(0), x0.size(1)}) : t;
  const at::Tensor a =
      schedule_.alpha_bar().to(levels.device()).index_select(0, levels.reshape({-1}));
  const at::Tensor weight =
      (1 + (a / (1 - a)).clamp_max(options_.snr_weight_cap)).to(torch::kFloat).view(levels.sizes());
  const at::Tensor error = (predicted - x0).pow(2).mean(-1);  // (B, N)
  StepLosses out;
  at::Tensor sum = options_.reconstruction_weight * (weight * error).mean();
  out.terms.emplace_back("reconstruction", sum.item<double>());
  if (extra_) {
    for (auto& [name, value] : extra_(predicted, x0)) {
      out.terms.emplace_back(name, value.item<double>());
      sum = sum + value;
    }
  }
  out.total = sum.item<double>();
  *total = sum;
  return out;
}

at::Tensor Trainer::draw_levels(int64_t batch, int64_t frames) const {
  const int64_t top = schedule_.steps() - 1;
  const int64_t low = std::clamp<int64_t>(options_.min_level, 0, top);
  // One level per window, broadcast over its frames.
  at::Tensor levels = torch::randint(low, schedule_.steps(), {batch, 1}, torch::kLong)
                          .expand({batch, frames})
                          .clone();
  const at::Tensor per_frame = torch::rand({batch}) < options_.frame_noise;
  const at::Tensor ramp = torch::rand({batch}) < 0.5;
  // Independent per frame.
  const at::Tensor independent =
      torch::randint(low, schedule_.steps(), {batch, frames}, torch::kLong);
  // A ramp a + b i / (N - 1), clamped to [0, 1]: a in [-1, 1], b in [0, 2], over [low, top].
  const at::Tensor a = torch::rand({batch, 1}) * 2 - 1, b = torch::rand({batch, 1}) * 2;
  const at::Tensor position = torch::linspace(0, 1, frames).unsqueeze(0);
  const at::Tensor ramps =
      ((a + b * position).clamp(0, 1) * static_cast<double>(top - low) + static_cast<double>(low))
          .round()
          .to(torch::kLong);
  const at::Tensor framed = torch::where(ramp.unsqueeze(1), ramps, independent);
  return torch::where(per_frame.unsqueeze(1), framed, levels);
}

void Trainer::restart_schedule(double learning_rate, int warmup_steps, int decay_steps,
                               int min_level) {
  options_.min_level = min_level;
  options_.learning_rate = learning_rate;
  options_.warmup_steps = warmup_steps;
  options_.decay_steps = decay_steps;
  options_.schedule_start = step_;
}

void Trainer::set_skip_error(double s) {
  model_->set_skip_error(s);
  ema_->set_skip_error(s);
}

namespace {

// An optimiser's key for a parameter's state: its TensorImpl's address, printed (LibTorch 1.13)
// or as it is (later versions key the map by the pointer).
template <typename States>
typename States::key_type state_key(const States&, const at::Tensor& parameter) {
  if constexpr (std::is_same_v<typename States::key_type, std::string>) {
    std::ostringstream key;
    key << parameter.unsafeGetTensorImpl();
    return key.str();
  } else {
    return static_cast<typename States::key_type>(parameter.unsafeGetTensorImpl());
  }
}

}  // namespace

void Trainer::rescale_features(const at::Tensor& k) {
  torch::NoGradGuard no_grad;
  model_->rescale_features(k);
  ema_->rescale_features(k);
  std_ = std_ / k.to(std_.options());
  // A weight w becomes c w (c = 1/k on the input's columns, k on the output's rows): its
  // gradient becomes g / c, so Adam's first moment is divided by c and its second by c^2.
  const auto [in, out, bias] = model_->feature_projections();
  const at::Tensor f = k.to(in.options());
  const std::pair<at::Tensor, at::Tensor> changed[] = {
      {in, f.unsqueeze(0)}, {out, 1 / f.unsqueeze(1)}, {bias, 1 / f}};
  auto& states = optimizer_->adam.state();
  int scaled = 0;
  for (const auto& [weight, gradient_gain] : changed) {
    const auto found = states.find(state_key(states, weight));
    if (found == states.end()) continue;  // no step yet
    auto& state = static_cast<torch::optim::AdamWParamState&>(*found->second);
    state.exp_avg().mul_(gradient_gain);
    state.exp_avg_sq().mul_(gradient_gain * gradient_gain);
    ++scaled;
  }
  FUSION_CHECK(step_ == 0 || scaled == 3, "AdamW's moments of the rescaled projections");
}

void Trainer::update_average() {
  torch::NoGradGuard no_grad;
  const double n = static_cast<double>(step_);
  const double decay = std::min(options_.ema_decay, (1 + n) / (10 + n));
  const auto raw = model_->parameters();
  auto averaged = ema_->parameters();
  for (size_t i = 0; i < raw.size(); ++i) averaged[i].mul_(decay).add_(raw[i], 1 - decay);
}

StepLosses Trainer::step(const at::Tensor& x0) {
  model_->train(true);
  const at::Tensor t = draw_levels(x0.size(0), x0.size(1)).to(x0.device());
  at::Tensor noise;
  if (x0.is_cpu()) {
    noise = torch::randn_like(x0);
  } else {
    // On a GPU the noise (and dropout) come from the device's generator, seeded each step from
    // the CPU's: a batch's noise drawn on the CPU would be the step's bottleneck, and the seed
    // keeps the run reproducible and its resume exact, since the CPU generator is saved.
    const int64_t seed = torch::randint(int64_t{1} << 62, {1}, torch::kLong).item<int64_t>();
    at::Generator generator = at::globalContext().defaultGenerator(x0.device());
    {
      std::lock_guard<std::mutex> lock(generator.mutex());
      generator.set_current_seed(static_cast<uint64_t>(seed));
    }
    noise = torch::randn(x0.sizes(), x0.options());
  }
  at::Tensor total;
  StepLosses out = losses(*model_, x0, t, noise, &total);
  auto& group = optimizer_->adam.param_groups()[0];
  static_cast<torch::optim::AdamWOptions&>(group.options()).lr(options_.learning_rate_at(step_));
  optimizer_->adam.zero_grad();
  total.backward();
  optimizer_->adam.step();
  ++step_;
  update_average();
  return out;
}

StepLosses Trainer::evaluate(const at::Tensor& x0, uint64_t seed) const {
  torch::InferenceMode inference;
  auto generator = at::make_generator<at::CPUGeneratorImpl>(seed);
  const at::Tensor t =
      torch::randint(schedule_.steps(), {x0.size(0)}, generator, torch::TensorOptions(torch::kLong))
          .to(x0.device());
  const at::Tensor noise =
      torch::randn(x0.sizes(), generator, x0.options().device(torch::kCPU)).to(x0.device());
  at::Tensor total;
  return losses(*ema_, x0, t, noise, &total);
}

at::Tensor Trainer::reconstruct(const at::Tensor& x0, int t, uint64_t seed) const {
  torch::InferenceMode inference;
  auto generator = at::make_generator<at::CPUGeneratorImpl>(seed);
  const at::Tensor noise =
      torch::randn(x0.sizes(), generator, x0.options().device(torch::kCPU)).to(x0.device());
  const at::Tensor steps = torch::full({x0.size(0)}, t, x0.options().dtype(torch::kLong));
  return ema_->forward(schedule_.add_noise(x0, noise, steps), steps);
}

namespace {

// Writes the archive `fill` builds to `path` through a temporary file, so a stopped run never
// leaves half a checkpoint.
Status save_atomically(const std::string& path,
                       const std::function<void(torch::serialize::OutputArchive&)>& fill) {
  const std::string temporary = path + ".partial";
  try {
    torch::serialize::OutputArchive archive;
    fill(archive);
    archive.save_to(temporary);
  } catch (const std::exception& e) {
    std::error_code ignored;
    std::filesystem::remove(temporary, ignored);
    return Status::error(ErrorCode::kIoError, cat("'", path, "': ", e.what()));
  }
  std::error_code ec;
  std::filesystem::rename(temporary, path, ec);
  if (ec) return Status::error(ErrorCode::kIoError, cat("'", path, "': ", ec.message()));
  return ok_status();
}

// What both kinds of file hold: version, config, options, metadata, step, statistics, and the
// weights `model` under "model.".
void write_prior(torch::serialize::OutputArchive& archive, const TrainOptions& options,
                 const std::string& metadata_json, int64_t step, const Denoiser& model,
                 const at::Tensor& mean, const at::Tensor& std) {
  archive.write("fusion_checkpoint_version", c10::IValue(static_cast<int64_t>(kCheckpointVersion)));
  archive.write("config", c10::IValue(model.config().to_json()));
  archive.write("train_options", c10::IValue(options.to_json()));
  archive.write("metadata", c10::IValue(metadata_json));
  archive.write("step", c10::IValue(step));
  for (const auto& [name, tensor] : model.named_state())
    archive.write("model." + name, tensor.cpu());
  archive.write("normalization.mean", mean.cpu());
  archive.write("normalization.std", std.cpu());
}

}  // namespace

Status Trainer::save(const std::string& path, const std::string& metadata_json) const {
  return save_atomically(path, [&](torch::serialize::OutputArchive& archive) {
    write_prior(archive, options_, metadata_json, step_, *model_, mean_, std_);
    for (const auto& [name, tensor] : ema_->named_state())
      archive.write("ema." + name, tensor.cpu());
    archive.write("rng", at::detail::getDefaultCPUGenerator().get_state());
    // The moments as CPU tensors (copies, on a GPU run), so that any build can resume the file.
    torch::serialize::OutputArchive optimizer;
    if (device().is_cpu()) {
      optimizer_->adam.save(optimizer);
    } else {
      move_state(optimizer_->adam, torch::kCPU);
      optimizer_->adam.save(optimizer);
      move_state(optimizer_->adam, device());
    }
    archive.write("optimizer", optimizer);
  });
}

Status Trainer::export_prior(const std::string& path, const std::string& metadata_json) const {
  return save_atomically(path, [&](torch::serialize::OutputArchive& archive) {
    write_prior(archive, options_, metadata_json, step_, *ema_, mean_, std_);
  });
}

Trainer Trainer::from_prior(const Prior& prior, TrainOptions options, ExtraLosses extra) {
  options.schedule_start = prior.step;
  Trainer trainer(prior.denoiser->config(), options, prior.mean.clone(), prior.std.clone(),
                  std::move(extra));
  const auto weights = prior.denoiser->named_state();
  FUSION_CHECK(trainer.model_->load_state(weights, "prior").ok(), "the prior's weights");
  FUSION_CHECK(trainer.ema_->load_state(weights, "prior").ok(), "the prior's weights");
  trainer.step_ = prior.step;
  return trainer;
}

Result<Trainer> Trainer::resume(const std::string& path, ExtraLosses extra) {
  FUSION_ASSIGN_OR_RETURN(auto archive, open_archive(path));
  FUSION_ASSIGN_OR_RETURN(Loaded loaded, load_model(archive, path));
  FUSION_ASSIGN_OR_RETURN(const TrainOptions options,
                          TrainOptions::from_json(loaded.options_json, path + ": train_options"));
  Trainer trainer(loaded.config, options, loaded.mean, loaded.std, std::move(extra));
  trainer.model_ = std::move(loaded.model);
  FUSION_ASSIGN_OR_RETURN(Loaded averaged, load_model(archive, path, "ema."));
  trainer.ema_ = std::move(averaged.model);
  trainer.optimizer_ = std::make_unique<Optimizer>(*trainer.model_, options);
  trainer.step_ = loaded.step;
  try {
    torch::serialize::InputArchive optimizer;
    archive.read("optimizer", optimizer);
    trainer.optimizer_->adam.load(optimizer);
    at::Tensor rng;
    archive.read("rng", rng);
    at::Generator generator = at::detail::getDefaultCPUGenerator();
    generator.set_state(rng);
  } catch (const c10::Error& e) {
    return corrupt(path, e.what_without_backtrace());
  }
  return trainer;
}

}  // namespace fusion::diffusion
