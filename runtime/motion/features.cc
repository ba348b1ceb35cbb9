#include "motion/features.h"

#include <ATen/ATen.h>

#include "body/skeleton.h"
#include "core/rotation_torch.h"

namespace fusion::motion {
namespace {

using body::kNumJoints;

// Rotates (..., T, k, 3) points or (..., T, 3) vectors by (..., 3, 3) window rotations.
at::Tensor rotate(const at::Tensor& r, const at::Tensor& v, int extra_dims) {
  auto m = r;
  for (int i = 0; i < extra_dims; ++i) m = m.unsqueeze(-3);
  return at::matmul(m, v.unsqueeze(-1)).squeeze(-1);
}

}  // namespace

Encoded encode(const body::TorchBody& body, const WorldMotion& motion,
               const FeatureParams& params) {
  const auto& trans = motion.translation;      // (..., T, 3)
  const auto& local = motion.local_rotations;  // (..., T, 55, 3, 3)
  const int64_t t_len = trans.size(-2);
  FUSION_CHECK(t_len >= 2, "encode needs at least two frames");
  const auto j0 = body.rest_offsets()[0].to(trans.dtype());  // rest pelvis position (3,)

  // Canonical frame: the first frame's heading removed, its pelvis's ground point at the origin.
  const auto root = local.select(-3, 0);                // (..., T, 3, 3)
  const auto yaw0 = heading_angle(root.select(-3, 0));  // (...)
  const auto canon = yaw_matrix(-yaw0);                 // (..., 3, 3)
  const auto pelvis0 = trans.select(-2, 0) + j0;        // (..., 3)
  auto origin = pelvis0.clone();
  origin.select(-1, 1).fill_(params.floor_height_m);

  const auto root_c = at::matmul(canon.unsqueeze(-3), root);                  // (..., T, 3, 3)
  const auto pelvis_c = rotate(canon, trans + j0 - origin.unsqueeze(-2), 1);  // (..., T, 3)
  const auto trans_c = pelvis_c - j0;

  // Root velocity in the previous frame's root frame; zero at frame 0.
  const auto dtrans = trans_c.narrow(-2, 1, t_len - 1) - trans_c.narrow(-2, 0, t_len - 1);
  const auto vel =
      at::matmul(root_c.narrow(-3, 0, t_len - 1).transpose(-1, -2), dtrans.unsqueeze(-1))
          .squeeze(-1);
  const auto root_velocity = at::cat({at::zeros_like(trans_c.narrow(-2, 0, 1)), vel}, -2);

  // Heading per frame in the canonical frame (0 at frame 0), orientation without heading.
  const auto yaw = heading_angle(root_c);  // (..., T)
  const auto heading = yaw_matrix(yaw);    // (..., T, 3, 3)
  const auto tilt = at::matmul(heading.transpose(-1, -2), root_c);

  // Joint positions from world forward kinematics, relative to the pelvis, heading removed.
  const auto fk = body::forward_kinematics(body, local, trans);
  const auto joints_w = fk.positions.narrow(-2, 0, kNumJoints);  // (..., T, 55, 3)
  const auto rel = joints_w - joints_w.narrow(-2, 0, 1);
  const auto heading_t = heading.transpose(-1, -2).unsqueeze(-3);  // (..., T, 1, 3, 3)
  const auto canon_t = canon.unsqueeze(-3).unsqueeze(-3);          // (..., 1, 1, 3, 3)
  auto joints_local = at::matmul(at::matmul(heading_t, canon_t), rel.unsqueeze(-1)).squeeze(-1);
  joints_local = at::cat({pelvis_c.unsqueeze(-2), joints_local.narrow(-2, 1, kNumJoints - 1)}, -2);

  // Foot contacts: slow and near the floor.
  std::vector<at::Tensor> contacts;
  for (size_t c = 0; c < body::kContactJoints.size(); ++c) {
    const auto p = joints_w.select(-2, body::kContactJoints[c]);  // (..., T, 3)
    auto speed = (p.narrow(-2, 1, t_len - 1) - p.narrow(-2, 0, t_len - 1)).norm(2, -1);
    speed = at::cat({speed.narrow(-1, 0, 1), speed}, -1);  // frame 0: next
    const double limit = c < 2 ? params.ankle_contact_height_m : params.foot_contact_height_m;
    const auto height = p.select(-1, 1) - params.floor_height_m;
    contacts.push_back(((speed < params.contact_speed_m) & (height < limit)).to(trans.dtype()));
  }

  const auto local_6d = matrix_to_rotation_6d(local.narrow(-3, 1, kNumJoints - 1)).flatten(-2);
  Encoded out;
  out.features =
      at::cat({root_velocity, matrix_to_rotation_6d(tilt), matrix_to_rotation_6d(heading), local_6d,
               joints_local.flatten(-2), at::stack(contacts, -1)},
              -1);
  out.canonicalization = {yaw0, origin};
  return out;
}

Decoded decode(const body::TorchBody& body, const at::Tensor& features,
               const Canonicalization& canonicalization) {
  const auto j0 = body.rest_offsets()[0].to(features.dtype());

  // Rotations: local joints, and the root from its tilt and heading.
  const auto local_rest =
      rotation_6d_to_matrix(features.narrow(-1, kLocalRotations, (kNumJoints - 1) * 6)
                                .unflatten(-1, {kNumJoints - 1, 6}));
  const auto tilt = rotation_6d_to_matrix(features.narrow(-1, kRootOrientation, 6));
  const auto yaw = heading_angle(rotation_6d_to_matrix(features.narrow(-1, kHeading, 6)));
  const auto root_c = at::matmul(yaw_matrix(yaw), tilt);  // (..., T, 3, 3)

  // Translation: each frame's pelvis entry, its position in the canonical frame.
  const auto trans_c = features.narrow(-1, kJointPositions, 3) - j0;  // (..., T, 3)

  // Back to the world.
  const auto uncanon = yaw_matrix(canonicalization.yaw);  // (..., 3, 3)
  const auto root_w = at::matmul(uncanon.unsqueeze(-3), root_c);
  const auto trans_w =
      rotate(uncanon, trans_c + j0, 1) + canonicalization.origin.unsqueeze(-2) - j0;

  Decoded out;
  out.motion.translation = trans_w;
  out.motion.local_rotations = at::cat({root_w.unsqueeze(-3), local_rest}, -3);
  out.fk = body::forward_kinematics(body, out.motion.local_rotations, trans_w);
  return out;
}

Decoded decode_canonical(const body::TorchBody& body, const at::Tensor& features,
                         double floor_height_m) {
  auto batch = features.sizes().vec();
  batch.resize(batch.size() - 2);
  Canonicalization c;
  c.yaw = at::zeros(batch, features.options());
  auto origin_shape = batch;
  origin_shape.push_back(3);
  c.origin = at::zeros(origin_shape, features.options());
  c.origin.select(-1, 1).fill_(floor_height_m);
  return decode(body, features, c);
}

at::Tensor crop_windows(const body::TorchBody& body, const at::Tensor& features,
                        const at::Tensor& offsets, int64_t frames) {
  FUSION_CHECK(features.dim() == 3 && offsets.dim() == 1 && offsets.size(0) == features.size(0),
               "crop_windows: features (B, N, D) and offsets (B,)");
  FUSION_CHECK(frames >= 2 && frames <= features.size(1), "crop_windows: 2 <= frames <= N");
  const int64_t b = features.size(0);
  const at::Tensor index = offsets.unsqueeze(1) + at::arange(frames, offsets.options());
  FUSION_CHECK(index.min().item<int64_t>() >= 0 && index.max().item<int64_t>() < features.size(1),
               "crop_windows: an offset runs past its window");
  const at::Tensor rows = at::arange(b, offsets.options()).unsqueeze(1);  // (B, 1)
  const Decoded world = decode_canonical(body, features);
  const WorldMotion cropped{world.motion.translation.index({rows, index}),
                            world.motion.local_rotations.index({rows, index})};
  at::Tensor out = encode(body, cropped).features;
  out.narrow(-1, kContacts, kFeatureDim - kContacts)
      .copy_(features.index({rows, index}).narrow(-1, kContacts, kFeatureDim - kContacts));
  return out;
}

}  // namespace fusion::motion
