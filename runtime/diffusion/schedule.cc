#include "diffusion/schedule.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace fusion::diffusion {

NoiseSchedule::NoiseSchedule(int steps) : steps_(steps) {
  auto abar = [](double s) {
    const double c = std::cos((s + 0.008) / 1.008 * M_PI / 2);
    return c * c;
  };
  double product = 1;
  for (int i = 0; i < steps; ++i) {
    const double beta =
        std::min(1 - abar((i + 1.0) / steps) / abar(static_cast<double>(i) / steps), 0.999);
    product *= 1 - beta;
    alpha_bar_values_.push_back(product);
  }
  alpha_bar_ = at::tensor(alpha_bar_values_, at::kDouble);
}

at::Tensor NoiseSchedule::add_noise(const at::Tensor& x0, const at::Tensor& noise,
                                    const at::Tensor& t) const {
  // t (B,) or (B, N): one level per window or per frame.
  std::vector<int64_t> shape(static_cast<size_t>(x0.dim()), 1);
  for (int64_t i = 0; i < t.dim(); ++i) shape[static_cast<size_t>(i)] = t.size(i);
  const at::Tensor a =
      alpha_bar_.to(t.device()).index_select(0, t.reshape({-1})).to(x0.scalar_type()).view(shape);
  return a.sqrt() * x0 + (1 - a).sqrt() * noise;
}

}  // namespace fusion::diffusion
