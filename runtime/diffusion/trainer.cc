#include "diffusion/trainer.h"

#include <torch/torch.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "core/strings.h"

namespace fusion::diffusion {
namespace {

constexpr int kCheckpointVersion = 1;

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

Result<Loaded> load_model(torch::serialize::InputArchive& archive, const std::string& path) {
  Loaded out;
  try {
    if (read_int(archive, "fusion_checkpoint_version") != kCheckpointVersion)
      return corrupt(path, "unknown version");
    FUSION_ASSIGN_OR_RETURN(
        out.config, denoiser_config_from_json(read_string(archive, "config"), path + ": config"));
    out.model = std::make_unique<Denoiser>(out.config);
    std::vector<std::pair<std::string, at::Tensor>> state;
    for (const auto& [name, tensor] : out.model->named_state()) {
      at::Tensor value;
      archive.read("model." + name, value);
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
    archive.load_from(path);
  } catch (const c10::Error& e) {
    return corrupt(path, e.what_without_backtrace());
  }
  return archive;
}

}  // namespace

std::string TrainOptions::to_json() const {
  return nlohmann::json({{"learning_rate", learning_rate},
                         {"weight_decay", weight_decay},
                         {"batch", batch},
                         {"seed", seed},
                         {"reconstruction_weight", reconstruction_weight}})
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
  } catch (const nlohmann::json::exception& e) {
    return Status::error(ErrorCode::kParseError, cat(what, ": ", e.what()));
  }
  return o;
}

Result<Prior> load_prior(const std::string& path) {
  FUSION_ASSIGN_OR_RETURN(auto archive, open_archive(path));
  FUSION_ASSIGN_OR_RETURN(Loaded loaded, load_model(archive, path));
  Prior prior;
  prior.denoiser = std::move(loaded.model);
  prior.denoiser->train(false);
  prior.mean = loaded.mean;
  prior.std = loaded.std;
  prior.step = loaded.step;
  prior.metadata_json = loaded.metadata_json;
  return prior;
}

struct Trainer::Optimizer {
  explicit Optimizer(const Denoiser& model, const TrainOptions& o)
      : adam(model.parameters(),
             torch::optim::AdamWOptions(o.learning_rate).weight_decay(o.weight_decay)) {}
  torch::optim::AdamW adam;
};

Trainer::Trainer(const DenoiserConfig& config, const TrainOptions& options, at::Tensor mean,
                 at::Tensor std, ExtraLosses extra)
    : config_(config),
      options_(options),
      model_(std::make_unique<Denoiser>(config)),
      mean_(std::move(mean)),
      std_(std::move(std)),
      extra_(std::move(extra)) {
  optimizer_ = std::make_unique<Optimizer>(*model_, options_);
}

Trainer::~Trainer() = default;
Trainer::Trainer(Trainer&&) noexcept = default;
Trainer& Trainer::operator=(Trainer&&) noexcept = default;

StepLosses Trainer::losses(const at::Tensor& x0, const at::Tensor& t, const at::Tensor& noise,
                           at::Tensor* total) const {
  const at::Tensor x_t = schedule_.add_noise(x0, noise, t);
  const at::Tensor predicted = model_->forward(x_t, t);
  StepLosses out;
  at::Tensor sum = options_.reconstruction_weight * torch::mse_loss(predicted, x0);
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

StepLosses Trainer::step(const at::Tensor& x0) {
  model_->train(true);
  const at::Tensor t = torch::randint(schedule_.steps(), {x0.size(0)}, torch::kLong);
  const at::Tensor noise = torch::randn_like(x0);
  at::Tensor total;
  StepLosses out = losses(x0, t, noise, &total);
  optimizer_->adam.zero_grad();
  total.backward();
  optimizer_->adam.step();
  ++step_;
  return out;
}

StepLosses Trainer::evaluate(const at::Tensor& x0, uint64_t seed) const {
  torch::NoGradGuard no_grad;
  const bool was_training = model_->is_training();
  model_->train(false);
  auto generator = at::make_generator<at::CPUGeneratorImpl>(seed);
  const at::Tensor t = torch::randint(schedule_.steps(), {x0.size(0)}, generator,
                                      torch::TensorOptions(torch::kLong));
  const at::Tensor noise = torch::randn(x0.sizes(), generator, x0.options());
  at::Tensor total;
  StepLosses out = losses(x0, t, noise, &total);
  model_->train(was_training);
  return out;
}

Status Trainer::save(const std::string& path, const std::string& metadata_json) const {
  const std::string temporary = path + ".partial";
  try {
    torch::serialize::OutputArchive archive;
    archive.write("fusion_checkpoint_version",
                  c10::IValue(static_cast<int64_t>(kCheckpointVersion)));
    archive.write("config", c10::IValue(config_.to_json()));
    archive.write("train_options", c10::IValue(options_.to_json()));
    archive.write("metadata", c10::IValue(metadata_json));
    archive.write("step", c10::IValue(step_));
    for (const auto& [name, tensor] : model_->named_state()) archive.write("model." + name, tensor);
    archive.write("normalization.mean", mean_);
    archive.write("normalization.std", std_);
    archive.write("rng", at::detail::getDefaultCPUGenerator().get_state());
    torch::serialize::OutputArchive optimizer;
    optimizer_->adam.save(optimizer);
    archive.write("optimizer", optimizer);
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

Result<Trainer> Trainer::resume(const std::string& path, ExtraLosses extra) {
  FUSION_ASSIGN_OR_RETURN(auto archive, open_archive(path));
  FUSION_ASSIGN_OR_RETURN(Loaded loaded, load_model(archive, path));
  FUSION_ASSIGN_OR_RETURN(const TrainOptions options,
                          TrainOptions::from_json(loaded.options_json, path + ": train_options"));
  Trainer trainer(loaded.config, options, loaded.mean, loaded.std, std::move(extra));
  trainer.model_ = std::move(loaded.model);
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
