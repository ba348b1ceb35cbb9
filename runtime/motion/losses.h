// The body-aware training terms of the paper (section 3.4) on denormalised feature windows
// (B, N, 508), differentiable in the predicted window:
//   geometry: mean squared distance (m^2) between the keypoints of the predicted and the true
//             window, both decoded into the canonical frame (rotations through forward
//             kinematics, the root integrated);
//   foot skating: mean squared velocity (m^2 per frame^2) of the predicted ankles and feet on
//             the frames where the true window has them in contact.
#pragma once

#include <ATen/core/Tensor.h>

#include "body/kinematics_torch.h"

namespace fusion::motion {

struct GeometryTerms {
  at::Tensor geometry;      // scalar
  at::Tensor foot_skating;  // scalar
};

GeometryTerms geometry_terms(const body::TorchBody& body, const at::Tensor& predicted,
                             const at::Tensor& truth);

}  // namespace fusion::motion
