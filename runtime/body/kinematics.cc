#include "body/kinematics.h"

#include "core/rotation.h"

namespace fusion::body {

Pose Pose::rest() {
  Pose pose;
  pose.axis_angle.fill(Eigen::Vector3f::Zero());
  return pose;
}

void forward_kinematics(const BodyModel& body, const std::array<Eigen::Matrix3f, kNumJoints>& local,
                        const Eigen::Vector3f& translation, FkFrame* out) {
  const auto& parents = keypoint_parents();
  const auto& offsets = body.rest_offsets();
  // Root, then every joint after its parent (SMPL-X orders parents first).
  out->rotations[0] = local[0];
  out->positions[0] = offsets[0] + translation;
  for (int j = 1; j < kNumJoints; ++j) {
    const int p = parents[j];
    out->rotations[j].noalias() = out->rotations[p] * local[j];
    out->positions[j].noalias() = out->positions[p] + out->rotations[p] * offsets[j];
  }
  // Fingertips: rigid children of the distal finger joints.
  for (int k = kNumJoints; k < kNumKeypoints; ++k) {
    const int p = parents[k];
    out->rotations[k] = out->rotations[p];
    out->positions[k].noalias() = out->positions[p] + out->rotations[p] * offsets[k];
  }
}

void forward_kinematics(const BodyModel& body, const Pose& pose, FkFrame* out) {
  std::array<Eigen::Matrix3f, kNumJoints> local;
  for (int j = 0; j < kNumJoints; ++j) local[j] = axis_angle_to_matrix(pose.axis_angle[j]);
  forward_kinematics(body, local, pose.translation, out);
}

}  // namespace fusion::body
