#include "body/kinematics_torch.h"

#include <ATen/ATen.h>

namespace fusion::body {
namespace {

at::Tensor to_tensor(const std::array<Eigen::Vector3f, kNumKeypoints>& points,
                     c10::ScalarType dtype) {
  auto t = at::empty({kNumKeypoints, 3}, at::kFloat);
  auto a = t.accessor<float, 2>();
  for (int k = 0; k < kNumKeypoints; ++k)
    for (int c = 0; c < 3; ++c) a[k][c] = points[k][c];
  return t.to(dtype);
}

}  // namespace

TorchBody::TorchBody(const BodyModel& body, c10::ScalarType dtype, c10::Device device)
    : dtype_(dtype) {
  offsets_ = to_tensor(body.rest_offsets(), dtype);
  rest_ = to_tensor(body.rest_positions(), dtype);

  const auto& sites = body.contact_sites();
  site_joints_ = at::empty({static_cast<int64_t>(sites.size())}, at::kLong);
  auto site_offsets = at::empty({static_cast<int64_t>(sites.size()), 3}, at::kFloat);
  for (size_t s = 0; s < sites.size(); ++s) {
    site_joints_[static_cast<int64_t>(s)] = sites[s].joint;
    for (int c = 0; c < 3; ++c) site_offsets[static_cast<int64_t>(s)][c] = sites[s].offset[c];
  }
  site_offsets_ = site_offsets.to(dtype);

  // Group keypoints by depth; remember where each parent sits within the previous level.
  const auto& depth = keypoint_depths();
  const auto& parents = keypoint_parents();
  const int max_depth = *std::max_element(depth.begin(), depth.end());
  std::array<int64_t, kNumKeypoints> slot{};
  std::vector<int64_t> order(kNumKeypoints);
  int64_t position = 0;
  for (int d = 0; d <= max_depth; ++d) {
    std::vector<int64_t> joints, parent_slots;
    for (int k = 0; k < kNumKeypoints; ++k) {
      if (depth[k] != d) continue;
      slot[k] = static_cast<int64_t>(joints.size());
      joints.push_back(k);
      parent_slots.push_back(parents[k] < 0 ? 0 : slot[parents[k]]);
      order[k] = position++;
    }
    levels_.push_back(
        {at::tensor(joints, at::kLong).to(device), at::tensor(parent_slots, at::kLong).to(device)});
  }
  level_order_ = at::tensor(order, at::kLong).to(device);
  offsets_ = offsets_.to(device);
  rest_ = rest_.to(device);
  site_joints_ = site_joints_.to(device);
  site_offsets_ = site_offsets_.to(device);
}

FkTensors forward_kinematics(const TorchBody& body, const at::Tensor& local_rotations,
                             const at::Tensor& translation) {
  // Fingertips carry no rotation of their own: append identities for them.
  auto eye = at::eye(3, local_rotations.options());
  auto tip_shape = local_rotations.sizes().vec();
  tip_shape[tip_shape.size() - 3] = kNumFingertips;
  const auto local = at::cat({local_rotations, eye.expand(tip_shape)}, -3);  // (..., 65, 3, 3)

  const auto& levels = body.levels();
  std::vector<at::Tensor> rotations, positions;
  rotations.reserve(levels.size());
  positions.reserve(levels.size());
  // Root level: the pelvis.
  rotations.push_back(local.narrow(-3, 0, 1));
  positions.push_back((body.rest_offsets()[0] + translation).unsqueeze(-2));
  for (size_t d = 1; d < levels.size(); ++d) {
    const auto& level = levels[d];
    const auto parent_rot =
        rotations.back().index_select(-3, level.parent_slots);  // (..., n, 3, 3)
    const auto parent_pos = positions.back().index_select(-2, level.parent_slots);  // (..., n, 3)
    const auto offsets = body.rest_offsets().index_select(0, level.joints);         // (n, 3)
    rotations.push_back(at::matmul(parent_rot, local.index_select(-3, level.joints)));
    positions.push_back(parent_pos + at::matmul(parent_rot, offsets.unsqueeze(-1)).squeeze(-1));
  }
  // Back from level order to keypoint order.
  return {at::cat(rotations, -3).index_select(-3, body.level_order()),
          at::cat(positions, -2).index_select(-2, body.level_order())};
}

at::Tensor site_positions(const TorchBody& body, const FkTensors& fk) {
  const auto rot = fk.rotations.index_select(-3, body.site_joints());  // (..., S, 3, 3)
  const auto pos = fk.positions.index_select(-2, body.site_joints());  // (..., S, 3)
  return pos + at::matmul(rot, body.site_offsets().unsqueeze(-1)).squeeze(-1);
}

at::Tensor keypoint_tensor(const std::vector<Keypoints>& frames) {
  at::Tensor out = at::empty({static_cast<int64_t>(frames.size()), kNumKeypoints, 3});
  auto a = out.accessor<float, 3>();
  for (size_t t = 0; t < frames.size(); ++t)
    for (int k = 0; k < kNumKeypoints; ++k)
      for (int c = 0; c < 3; ++c) a[static_cast<int64_t>(t)][k][c] = frames[t][k][c];
  return out;
}

at::Tensor keypoint_tensor(const BodyModel& body, const std::vector<Pose>& poses) {
  std::vector<Keypoints> frames(poses.size());
  FkFrame fk;
  for (size_t t = 0; t < poses.size(); ++t) {
    forward_kinematics(body, poses[t], &fk);
    frames[t] = fk.positions;
  }
  return keypoint_tensor(frames);
}

}  // namespace fusion::body
