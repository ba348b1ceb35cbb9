#include "diffusion/denoiser.h"

#include <ATen/autocast_mode.h>
#include <torch/torch.h>

#include <charconv>
#include <cmath>
#include <map>

#include "core/strings.h"
#include "diffusion/autocast.h"
#include "diffusion/schedule.h"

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

// One pre-norm encoder layer: h + Attn(LN(h)), then h + MLP(LN(h)).
struct EncoderLayer : torch::nn::Module {
  EncoderLayer(const DenoiserConfig& c)
      : heads(c.heads),
        norm1(
            register_module("norm1", torch::nn::LayerNorm(torch::nn::LayerNormOptions({c.width})))),
        qkv(register_module("qkv", torch::nn::Linear(c.width, 3 * c.width))),
        projection(register_module("projection", torch::nn::Linear(c.width, c.width))),
        norm2(
            register_module("norm2", torch::nn::LayerNorm(torch::nn::LayerNormOptions({c.width})))),
        mlp1(register_module("mlp1", torch::nn::Linear(c.width, c.feedforward))),
        mlp2(register_module("mlp2", torch::nn::Linear(c.feedforward, c.width))),
        dropout(register_module("dropout", torch::nn::Dropout(c.dropout))) {}

  // h (B, N, W) -> (B, N, W).
  torch::Tensor forward(torch::Tensor h) {
    const int64_t b = h.size(0), n = h.size(1), w = h.size(2), d = w / heads;
    // (3, B, H, N, d): queries, keys and values per head.
    const auto parts = qkv(norm1(h)).view({b, n, 3, heads, d}).permute({2, 0, 3, 1, 4});
    const auto scores = torch::matmul(parts[0], parts[1].transpose(-2, -1)) / std::sqrt(double(d));
    const auto attended = torch::matmul(torch::softmax(scores, -1), parts[2]);  // (B, H, N, d)
    h = h + dropout(projection(attended.transpose(1, 2).reshape({b, n, w})));
    return h + dropout(mlp2(dropout(torch::gelu(mlp1(norm2(h))))));
  }

  int64_t heads;
  torch::nn::LayerNorm norm1;
  torch::nn::Linear qkv, projection;
  torch::nn::LayerNorm norm2;
  torch::nn::Linear mlp1, mlp2;
  torch::nn::Dropout dropout;
};

}  // namespace

struct DenoiserNet : torch::nn::Module {
  DenoiserNet(const DenoiserConfig& c, const at::Tensor& alpha_bar)
      : input(register_module("input", torch::nn::Linear(c.feature_dim, c.width))),
        time1(register_module("time1", torch::nn::Linear(c.width, c.width))),
        time2(register_module("time2", torch::nn::Linear(c.width, c.width))),
        final_norm(register_module("final_norm",
                                   torch::nn::LayerNorm(torch::nn::LayerNormOptions({c.width})))),
        output(register_module("output", torch::nn::Linear(c.width, c.feature_dim))) {
    for (int i = 0; i < c.layers; ++i)
      layers.push_back(register_module(cat("layer", i), std::make_shared<EncoderLayer>(c)));
    time_table = register_buffer("time_table", sinusoid_table(alpha_bar.size(0), c.width));
    position_table = register_buffer("position_table", sinusoid_table(c.frames, c.width));
    abar = alpha_bar.to(torch::kDouble);
    set_skip(c.skip_error);
    // The output starts at zero: an untrained model predicts the data mean.
    torch::NoGradGuard no_grad;
    output->weight.zero_();
    output->bias.zero_();
  }

  // x_t (B, N, D), t (B, N) int64 -> x0 (B, N, D).
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& t) {
    const int64_t n = x.size(1);
    const auto level = time_table.index_select(0, t.reshape({-1})).view({t.size(0), t.size(1), -1});
    auto h = input(x) + time2(torch::silu(time1(level))) + position_table.slice(0, 0, n);
    for (auto& layer : layers) h = layer->forward(h);
    // The output projection in FP32 even under bf16 autocast: x0 comes out of it whole but at the
    // nearly clean levels, and bf16's 8 bits would round a walked-off pelvis entry to centimetres.
    const c10::DeviceType device = x.device().type();
    const bool autocast = autocast_enabled(device);
    set_autocast(device, false);
    torch::Tensor x0 = output(final_norm(h).to(torch::kFloat));
    set_autocast(device, autocast);
    if (!skip_in.defined()) return x0;
    const auto flat = t.reshape({-1});
    const auto gain_in = skip_in.to(x.device()).index_select(0, flat).view({t.size(0), n, 1});
    const auto gain_out = skip_out.to(x.device()).index_select(0, flat).view({t.size(0), n, 1});
    return gain_in * x + gain_out * x0;
  }

  // The blend of F's x0 (error s) with the input's own estimate x_t / sqrt(abar) (error
  // sqrt((1 - abar) / abar)), each weighed by its inverse variance:
  //   x0 = c_in x_t + (1 - c_in sqrt(abar)) F,   c_in = sqrt(abar) s^2 / (abar s^2 + 1 - abar).
  // Nearly clean, the input decides; from the level where its noise passes F's error, F does.
  // Derived from the config, not saved as state: an x0 model branches onto it with its weights.
  void set_skip(double s) {
    skip_in = at::Tensor();
    skip_out = at::Tensor();
    if (s <= 0) return;
    const auto gain = abar.sqrt() * (s * s) / (abar * (s * s) + 1 - abar);
    skip_in = gain.to(torch::kFloat);
    skip_out = (1 - gain * abar.sqrt()).to(torch::kFloat);
  }

  torch::nn::Linear input, time1, time2;
  std::vector<std::shared_ptr<EncoderLayer>> layers;
  torch::nn::LayerNorm final_norm;
  torch::nn::Linear output;
  torch::Tensor time_table, position_table;
  torch::Tensor abar;               // (T,) the schedule's, double
  torch::Tensor skip_in, skip_out;  // (T,) c_in and c_out; undefined: no skip path
};

struct Denoiser::Impl {
  std::shared_ptr<DenoiserNet> net;
};

Denoiser::Denoiser(const DenoiserConfig& config)
    : config_(config), impl_(std::make_unique<Impl>()) {
  const NoiseSchedule schedule;
  impl_->net = std::make_shared<DenoiserNet>(config, schedule.alpha_bar());
  impl_->net->eval();
}

Denoiser::~Denoiser() = default;
Denoiser::Denoiser(Denoiser&&) noexcept = default;
Denoiser& Denoiser::operator=(Denoiser&&) noexcept = default;

namespace {
// t (B,) or (B, N) -> (B, N).
at::Tensor per_frame(const at::Tensor& t, int64_t frames) {
  FUSION_CHECK(t.dim() == 1 || (t.dim() == 2 && t.size(1) == frames), "t must be (B,) or (B, N)");
  return t.dim() == 1 ? t.unsqueeze(1).expand({t.size(0), frames}) : t;
}
}  // namespace

at::Tensor Denoiser::forward(const at::Tensor& x_t, const at::Tensor& t) const {
  return impl_->net->forward(x_t, per_frame(t, x_t.size(1)));
}

std::vector<at::Tensor> Denoiser::parameters() const { return impl_->net->parameters(); }

int64_t Denoiser::parameter_count() const {
  int64_t n = 0;
  for (const auto& p : impl_->net->parameters()) n += p.numel();
  return n;
}

void Denoiser::set_skip_error(double s) {
  FUSION_CHECK(s >= 0 && s <= 1, "the skip path's error in [0, 1]");
  config_.skip_error = s;
  impl_->net->set_skip(s);
}

std::array<at::Tensor, 3> Denoiser::feature_projections() const {
  const DenoiserNet& net = *impl_->net;
  return {net.input->weight, net.output->weight, net.output->bias};
}

void Denoiser::rescale_features(const at::Tensor& k) {
  FUSION_CHECK(k.dim() == 1 && k.size(0) == config_.feature_dim && (k > 0).all().item<bool>(),
               "one positive factor per feature");
  torch::NoGradGuard no_grad;
  const auto [in, out, bias] = feature_projections();
  const at::Tensor f = k.to(in.options());
  in.div_(f.unsqueeze(0));
  out.mul_(f.unsqueeze(1));
  bias.mul_(f);
}

void Denoiser::to(c10::Device device) { impl_->net->to(device); }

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

Denoiser deepened(const Denoiser& trained, int extra) {
  FUSION_CHECK(extra >= 1, cat("deepened: at least one layer more, not ", extra));
  DenoiserConfig config = trained.config();
  const int layers = config.layers;
  config.layers += extra;
  config.name = cat(config.name, " +", extra, " layers");
  Denoiser deeper(config);
  std::map<std::string, at::Tensor> kept;
  for (const auto& [name, tensor] : trained.named_state()) kept.emplace(name, tensor);
  torch::NoGradGuard no_grad;
  for (auto& [name, tensor] : deeper.named_state()) {
    const auto it = kept.find(name);
    if (it != kept.end()) {
      tensor.copy_(it->second);
      continue;
    }
    // A new layer's tensor: "layerK.<module>.<tensor>" with K >= layers.
    int k = -1;
    if (name.rfind("layer", 0) == 0) std::from_chars(name.data() + 5, name.data() + name.size(), k);
    FUSION_CHECK(k >= layers,
                 cat("deepened: '", name, "' is neither the trained network's nor a new layer's"));
    const bool branch_end =
        name.find(".projection.") != std::string::npos || name.find(".mlp2.") != std::string::npos;
    if (branch_end) tensor.zero_();
  }
  if (trained.is_training()) deeper.train(true);
  return deeper;
}

}  // namespace fusion::diffusion
