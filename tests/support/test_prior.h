// A prior for solver and optimiser tests: the tiny denoiser, untrained or with random weights,
// whose statistics centre it on a body standing at the canonical origin. The untrained one
// (weight_scale 0) predicts that standing body whatever its input; random weights make the
// prediction depend on the noise and vary from frame to frame, as a trained prior's does.
#pragma once

#include "diffusion/trainer.h"

namespace fusion::testing {

diffusion::Prior standing_prior(double feature_std, double weight_scale = 0, uint64_t seed = 1);

}  // namespace fusion::testing
