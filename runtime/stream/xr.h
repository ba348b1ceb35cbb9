// OpenXR / WebXR conventions at the edge of the runtime, and their SMPL-X equivalents.
//
// Trackers report the view (eye midpoint) pose of the head, and for each hand 26 joint poses
// (XR_HAND_JOINT_PALM_EXT .. XR_HAND_JOINT_LITTLE_TIP_EXT) whose -Z axis points along the bone
// towards the fingertip and +Y out of the back of the hand; the view looks along -Z with +Y up.
// SMPL-X's rest pose is a T-pose facing +Z with palms down, every world rotation identity. These
// functions turn one into the other; pure, thread-safe.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>

#include "body/body_model.h"

namespace fusion::stream {

inline constexpr int kNumXrHandJoints = 26;
inline constexpr int kXrWrist = 1;

// World rotation of the SMPL-X head joint from the view orientation, and back.
Eigen::Matrix3f head_from_xr(const Eigen::Quaternionf& view);
Eigen::Quaternionf head_to_xr(const Eigen::Matrix3f& head);

// World rotation of a SMPL-X hand joint (wrist or finger) from the XR joint's, and back.
Eigen::Matrix3f hand_from_xr(const Eigen::Quaternionf& joint, bool left);
Eigen::Quaternionf hand_to_xr(const Eigen::Matrix3f& joint, bool left);

// The eye midpoint relative to the head joint in the head joint's frame (from the rest pose):
// view position = head position + head rotation * eye_offset.
Eigen::Vector3f eye_offset(const body::BodyModel& body);

// For each XR hand joint, the SMPL-X keypoint it measures (a joint or fingertip of that hand),
// or -1 for the palm and the metacarpals SMPL-X does not have.
const std::array<int, kNumXrHandJoints>& xr_hand_keypoints(bool left);

}  // namespace fusion::stream
