#include "support/test_prior.h"

#include <torch/torch.h>

#include "body/body_model.h"
#include "body/kinematics_torch.h"
#include "diffusion/config.h"
#include "motion/features.h"

namespace fusion::testing {

diffusion::Prior standing_prior(double feature_std, double weight_scale, uint64_t seed) {
  const auto body = body::BodyModel::default_body();
  const body::TorchBody torch_body(*body);
  // Two frames of the rest pose with its feet on the floor; frame 1's features are a standing
  // frame's (frame 0 has no velocity to speak of either).
  motion::WorldMotion still;
  still.translation = torch::zeros({2, 3});
  still.translation.select(1, 1).fill_(body->pelvis_height_m());
  still.translation -= torch_body.rest_offsets()[0];
  still.local_rotations = torch::eye(3).expand({2, body::kNumJoints, 3, 3}).clone();
  diffusion::Prior prior;
  prior.mean = motion::encode(torch_body, still).features[1].clone();
  prior.std = torch::full({motion::kFeatureDim}, feature_std);
  prior.denoiser = std::make_unique<diffusion::Denoiser>(*diffusion::denoiser_config("tiny"));
  if (weight_scale > 0) {
    torch::NoGradGuard no_grad;
    auto generator = at::make_generator<at::CPUGeneratorImpl>(seed);
    for (auto& p : prior.denoiser->parameters())
      p.copy_(torch::randn(p.sizes(), generator, p.options()) * weight_scale);
  }
  prior.freeze();
  return prior;
}

}  // namespace fusion::testing
