// Allocation-free forward kinematics on Eigen types, for the per-frame path and data tools.
// The same maths as kinematics_torch.h (a test holds them equal).
//
// SMPL-X convention: a joint's world rotation is its parent's times its local rotation; its
// world position is its parent's plus the parent's world rotation times its rest offset; the
// pelvis sits at rest_position(pelvis) + translation. Fingertips are rigid children of the distal
// finger joints. Thread-safe: reads the model, writes only `out`.
#pragma once

#include <Eigen/Core>
#include <array>

#include "body/body_model.h"
#include "body/skeleton.h"
#include "core/eigen_arrays.h"

namespace fusion::body {

// SMPL-X pose parameters of one frame.
struct Pose {
  Eigen::Vector3f translation = Eigen::Vector3f::Zero();  // world, metres (SMPL-X `transl`)
  std::array<Eigen::Vector3f, kNumJoints> axis_angle =    // local rotations, radians; [0] global
      zeros<Eigen::Vector3f, kNumJoints>();

  // The rest pose at the origin (what a default Pose is).
  static Pose rest();
};

struct FkFrame {
  std::array<Eigen::Matrix3f, kNumKeypoints> rotations;  // world rotation of each keypoint
  std::array<Eigen::Vector3f, kNumKeypoints> positions;  // world positions, metres
};

// Local rotation matrices (one per joint) and translation to world keypoints.
void forward_kinematics(const BodyModel& body, const std::array<Eigen::Matrix3f, kNumJoints>& local,
                        const Eigen::Vector3f& translation, FkFrame* out);

// Axis-angle pose to world keypoints.
void forward_kinematics(const BodyModel& body, const Pose& pose, FkFrame* out);

// World position of a contact site given the frame's keypoints.
inline Eigen::Vector3f site_position(const ContactSite& site, const FkFrame& frame) {
  return frame.positions[site.joint] + frame.rotations[site.joint] * site.offset;
}

}  // namespace fusion::body
