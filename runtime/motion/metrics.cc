#include "motion/metrics.h"

#include <ATen/ATen.h>

#include "body/skeleton.h"
#include "core/rotation_torch.h"
#include "motion/features.h"

namespace fusion::motion {

double foot_skating_ratio(const at::Tensor& positions, const SkatingParams& params) {
  const int64_t frames = positions.size(0);
  if (frames < 2) return 0;
  const at::Tensor feet =
      positions.index_select(1, at::tensor({int64_t{body::kLeftFoot}, int64_t{body::kRightFoot}}));
  const at::Tensor low =
      (feet.select(2, 1).slice(0, 0, -1) - params.floor_height_m) < params.max_height_m;
  const at::Tensor step = feet.slice(0, 1) - feet.slice(0, 0, -1);  // (T-1, 2, 3)
  const at::Tensor horizontal =
      (step.select(2, 0).pow(2) + step.select(2, 2).pow(2)).sqrt();  // (T-1, 2)
  const at::Tensor skating = (low & (horizontal > params.min_slide_m)).any(1);
  return skating.to(at::kDouble).sum().item<double>() / static_cast<double>(frames - 1);
}

double position_consistency_m(const body::TorchBody& body, const at::Tensor& features) {
  at::NoGradGuard no_grad;
  const Decoded d = decode_canonical(body, features.unsqueeze(0));
  const at::Tensor world = d.fk.positions[0].slice(1, 0, body::kNumJoints);  // (T, 55, 3)
  const at::Tensor root = d.fk.rotations[0].select(1, 0);                    // (T, 3, 3)
  // Into each frame's heading frame, relative to the pelvis, as the feature block states them.
  const at::Tensor yaw = heading_angle(root);  // (T,)
  const at::Tensor unturn = yaw_matrix(-yaw);  // (T, 3, 3)
  const at::Tensor relative = world - world.slice(1, 0, 1);
  const at::Tensor local = at::matmul(unturn.unsqueeze(1), relative.unsqueeze(-1)).squeeze(-1);
  const at::Tensor stated =
      features.slice(-1, kJointPositions, kJointPositions + 165).view({-1, 55, 3});
  return (local.slice(1, 1) - stated.slice(1, 1)).norm(2, -1).mean().item<double>();
}

}  // namespace fusion::motion
