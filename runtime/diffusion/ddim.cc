#include "diffusion/ddim.h"

#include <torch/torch.h>

#include <cmath>

namespace fusion::diffusion {
namespace {

// A DDIM step whose activations are recomputed in backward (gradient to the input only).
struct CheckpointedStep : torch::autograd::Function<CheckpointedStep> {
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, torch::Tensor x,
                               int64_t model, int64_t schedule, int64_t t, int64_t t_prev) {
    ctx->save_for_backward({x});
    ctx->saved_data["model"] = model;
    ctx->saved_data["schedule"] = schedule;
    ctx->saved_data["t"] = t;
    ctx->saved_data["t_prev"] = t_prev;
    return ddim_step(*reinterpret_cast<const Denoiser*>(model),
                     *reinterpret_cast<const NoiseSchedule*>(schedule), x, static_cast<int>(t),
                     static_cast<int>(t_prev));
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grad) {
    const auto x = ctx->get_saved_variables()[0].detach().requires_grad_(true);
    torch::AutoGradMode enable(true);
    const auto y =
        ddim_step(*reinterpret_cast<const Denoiser*>(ctx->saved_data["model"].toInt()),
                  *reinterpret_cast<const NoiseSchedule*>(ctx->saved_data["schedule"].toInt()), x,
                  static_cast<int>(ctx->saved_data["t"].toInt()),
                  static_cast<int>(ctx->saved_data["t_prev"].toInt()));
    const auto gx = torch::autograd::grad({y}, {x}, {grad[0]})[0];
    return {gx, torch::Tensor(), torch::Tensor(), torch::Tensor(), torch::Tensor()};
  }
};

}  // namespace

std::vector<int> ddim_timesteps(int total_steps, int k, int start) {
  const int first = start < 0 ? total_steps - 1 : std::min(start, total_steps - 1);
  std::vector<int> out;
  for (int i = 0; i < k; ++i) {
    out.push_back(first - static_cast<int>(std::floor(static_cast<double>(i) * (first + 1) / k)));
  }
  return out;
}

at::Tensor ddim_step(const Denoiser& model, const NoiseSchedule& schedule, const at::Tensor& x_t,
                     int t, int t_prev) {
  const auto steps = torch::full({x_t.size(0)}, t, torch::kLong);
  const at::Tensor x0 = model.forward(x_t, steps);
  if (t_prev < 0) return x0;
  const double a = schedule.alpha_bar(t), a_prev = schedule.alpha_bar(t_prev);
  const at::Tensor eps = (x_t - std::sqrt(a) * x0) / std::sqrt(1 - a);
  return std::sqrt(a_prev) * x0 + std::sqrt(1 - a_prev) * eps;
}

at::Tensor ddim_sample_levels(const Denoiser& model, const NoiseSchedule& schedule,
                              const at::Tensor& x_t, const at::Tensor& levels, int k) {
  const at::Tensor abar = schedule.alpha_bar().to(torch::kFloat);
  auto level_at = [&](int step) { return torch::floor_divide(levels * (k - step), k); };
  at::Tensor x = x_t;
  // A frame at level 0 is clean context: it is returned as it came, not as the network
  // re-predicts it (an x0-predictor is not the identity even at t = 0, and a rolling window
  // that took its past back from the network every tick would drift by that error each tick).
  const at::Tensor clean = (levels == 0).unsqueeze(-1);
  for (int step = 0;; ++step) {
    const at::Tensor t = level_at(step);
    const at::Tensor x0 = at::where(clean, x_t, model.forward(x, t));
    if (step + 1 == k) return x0;
    const at::Tensor t_prev = level_at(step + 1);
    const at::Tensor a = abar.index_select(0, t.reshape({-1})).view(t.sizes()).unsqueeze(-1);
    const at::Tensor a_prev =
        abar.index_select(0, t_prev.reshape({-1})).view(t.sizes()).unsqueeze(-1);
    const at::Tensor eps = (x - a.sqrt() * x0) / (1 - a).sqrt();
    x = a_prev.sqrt() * x0 + (1 - a_prev).sqrt() * eps;
  }
}

at::Tensor ddim_sample(const Denoiser& model, const NoiseSchedule& schedule, const at::Tensor& x_T,
                       const DdimOptions& options) {
  const std::vector<int> ts = ddim_timesteps(schedule.steps(), options.steps, options.start);
  at::Tensor x = x_T;
  for (size_t i = 0; i < ts.size(); ++i) {
    const int t_prev = i + 1 < ts.size() ? ts[i + 1] : -1;
    if (options.checkpoint && x.requires_grad()) {
      x = CheckpointedStep::apply(x, reinterpret_cast<int64_t>(&model),
                                  reinterpret_cast<int64_t>(&schedule), ts[i], t_prev);
    } else {
      x = ddim_step(model, schedule, x, ts[i], t_prev);
    }
  }
  return x;
}

}  // namespace fusion::diffusion
