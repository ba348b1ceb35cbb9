#include "diffusion/denoiser.h"

#include <torch/torch.h>

#include <cmath>
#include <map>

#include "core/strings.h"

namespace fusion::diffusion {
namespace {

// (L, W) sinusoidal table: even columns sin, odd cos, frequencies 10000^(-2i/W).
torch::Tensor sinusoid_table(int64_t length, int64_t width) {
  const auto position = torch::arange(length, torch::kFloat).unsqueeze(1);
  const auto frequency =
      torch::exp(torch::arange(0, width, 2, torch::kFloat) * (-std::log(10000.0) / width));
  auto table = torch::zeros({length, width});
  table.index_put_({torch::indexing::Slice(), torch::indexing::Slice(0, torch::indexing::None, 2)},
                   torch::sin(position * frequency));
  table.index_put_({torch::indexing::Slice(), torch::indexing::Slice(1, torch::indexing::None, 2)},
                   torch::cos(position * frequency));
  return table;
}

}  // namespace

struct DenoiserNet : torch::nn::Module {
  DenoiserNet(const DenoiserConfig& c, int steps)
      : input(register_module("input", torch::nn::Linear(c.feature_dim, c.width))),
        time1(register_module("time1", torch::nn::Linear(c.width, c.width))),
        time2(register_module("time2", torch::nn::Linear(c.width, c.width))),
        encoder(register_module("encoder",
                                torch::nn::TransformerEncoder(torch::nn::TransformerEncoderOptions(
                                    torch::nn::TransformerEncoderLayerOptions(c.width, c.heads)
                                        .dim_feedforward(c.feedforward)
                                        .dropout(c.dropout)
                                        .activation(torch::kGELU),
                                    c.layers)))),
        output(register_module("output", torch::nn::Linear(c.width, c.feature_dim))) {
    time_table = register_buffer("time_table", sinusoid_table(steps, c.width));
    position_table = register_buffer("position_table", sinusoid_table(c.frames + 1, c.width));
  }

  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& t) {
    const int64_t n = x.size(1);
    auto time = time2(torch::silu(time1(time_table.index_select(0, t))));  // (B, W)
    auto tokens = torch::cat({time.unsqueeze(1), input(x)}, 1);            // (B, N + 1, W)
    tokens = tokens + position_table.slice(0, 0, n + 1).unsqueeze(0);
    auto h = encoder(tokens.transpose(0, 1)).transpose(0, 1);  // the encoder is sequence-first
    return output(h.slice(1, 1, n + 1));
  }

  torch::nn::Linear input, time1, time2;
  torch::nn::TransformerEncoder encoder;
  torch::nn::Linear output;
  torch::Tensor time_table, position_table;
};

struct Denoiser::Impl {
  std::shared_ptr<DenoiserNet> net;
};

Denoiser::Denoiser(const DenoiserConfig& config)
    : config_(config), impl_(std::make_unique<Impl>()) {
  impl_->net = std::make_shared<DenoiserNet>(config, 300);
  impl_->net->eval();
}

Denoiser::~Denoiser() = default;
Denoiser::Denoiser(Denoiser&&) noexcept = default;
Denoiser& Denoiser::operator=(Denoiser&&) noexcept = default;

at::Tensor Denoiser::forward(const at::Tensor& x_t, const at::Tensor& t) const {
  return impl_->net->forward(x_t, t);
}

std::vector<at::Tensor> Denoiser::parameters() const { return impl_->net->parameters(); }

int64_t Denoiser::parameter_count() const {
  int64_t n = 0;
  for (const auto& p : impl_->net->parameters()) n += p.numel();
  return n;
}

void Denoiser::train(bool on) { impl_->net->train(on); }
bool Denoiser::is_training() const { return impl_->net->is_training(); }

std::vector<std::pair<std::string, at::Tensor>> Denoiser::named_state() const {
  std::vector<std::pair<std::string, at::Tensor>> out;
  for (const auto& p : impl_->net->named_parameters()) out.emplace_back(p.key(), p.value());
  for (const auto& b : impl_->net->named_buffers()) out.emplace_back(b.key(), b.value());
  return out;
}

Status Denoiser::load_state(const std::vector<std::pair<std::string, at::Tensor>>& state,
                            const std::string& what) {
  std::map<std::string, at::Tensor> given(state.begin(), state.end());
  torch::NoGradGuard no_grad;
  for (auto& [name, tensor] : named_state()) {
    const auto it = given.find(name);
    if (it == given.end())
      return Status::error(ErrorCode::kInvalidArgument, cat(what, ": no tensor '", name, "'"));
    if (it->second.sizes() != tensor.sizes()) {
      return Status::error(ErrorCode::kInvalidArgument,
                           cat(what, ": tensor '", name, "' has shape ", it->second.sizes(),
                               ", the config needs ", tensor.sizes()));
    }
    tensor.copy_(it->second);
  }
  return ok_status();
}

}  // namespace fusion::diffusion
