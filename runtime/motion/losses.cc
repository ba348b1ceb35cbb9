#include "motion/losses.h"

#include <ATen/ATen.h>

#include "body/skeleton.h"
#include "motion/features.h"

namespace fusion::motion {

GeometryTerms geometry_terms(const body::TorchBody& body, const at::Tensor& predicted,
                             const at::Tensor& truth) {
  const Decoded p = decode_canonical(body, predicted);
  at::Tensor true_positions;
  {
    at::NoGradGuard no_grad;
    true_positions = decode_canonical(body, truth).fk.positions;
  }
  GeometryTerms out;
  out.geometry = (p.fk.positions - true_positions).pow(2).sum(-1).mean();
  // Velocities of the contact joints between consecutive frames, where the truth is in contact.
  const at::Tensor joints =
      at::tensor(std::vector<int64_t>(body::kContactJoints.begin(), body::kContactJoints.end()))
          .to(predicted.device());
  const at::Tensor feet = p.fk.positions.index_select(-2, joints);  // (B, N, 4, 3)
  const at::Tensor velocity = feet.slice(-3, 1) - feet.slice(-3, 0, -1);
  const at::Tensor contact =
      (truth.slice(-1, kContacts, kContacts + 4).slice(-2, 0, -1) > 0.5).to(velocity.dtype());
  out.foot_skating = (velocity.pow(2).sum(-1) * contact).mean();
  return out;
}

}  // namespace fusion::motion
