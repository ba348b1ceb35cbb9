// Motion quality figures used by reports (fusion-sample, evaluation).
//
// foot_skating_ratio: the share of frame steps (t -> t+1) on which a foot (SMPL-X joints 10, 11)
//   below 5 cm above the floor at t moves more than 2.5 cm horizontally.
// position_consistency_m: mean distance between the joint positions a feature window states
//   (block [339, 504): relative to the pelvis, heading frame) and forward kinematics of the
//   rotations it states; 0 for a window encoded from real motion.
#pragma once

#include <ATen/core/Tensor.h>

#include "body/kinematics_torch.h"

namespace fusion::motion {

struct SkatingParams {
  double floor_height_m = 0;
  double max_height_m = 0.05;
  double min_slide_m = 0.025;  // per frame
};

// positions (T, 65, 3), world, Y up.
double foot_skating_ratio(const at::Tensor& positions, const SkatingParams& params = {});

// features (T, 508), denormalised.
double position_consistency_m(const body::TorchBody& body, const at::Tensor& features);

}  // namespace fusion::motion
