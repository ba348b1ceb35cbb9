// The SMPL-X kinematic tree: 55 joints with names and parents, plus 10 fingertip end-effectors.
// Keypoints are the joints followed by the fingertips (65 in all), the order every task and
// metric uses. Constant data; thread-safe.
#pragma once

#include <array>
#include <string_view>

namespace fusion::body {

inline constexpr int kNumJoints = 55;
inline constexpr int kNumBodyJoints = 21;  // joints 1..21: what SMPL-X calls body_pose
inline constexpr int kNumHandJoints = 15;  // per hand
inline constexpr int kNumFingertips = 10;
inline constexpr int kNumKeypoints = kNumJoints + kNumFingertips;

enum Joint : int {
  kPelvis = 0,
  kLeftHip,
  kRightHip,
  kSpine1,
  kLeftKnee,
  kRightKnee,
  kSpine2,
  kLeftAnkle,
  kRightAnkle,
  kSpine3,
  kLeftFoot,
  kRightFoot,
  kNeck,
  kLeftCollar,
  kRightCollar,
  kHead,
  kLeftShoulder,
  kRightShoulder,
  kLeftElbow,
  kRightElbow,
  kLeftWrist,
  kRightWrist,
  kJaw,
  kLeftEye,
  kRightEye,
  kLeftIndex1,
  kLeftIndex2,
  kLeftIndex3,
  kLeftMiddle1,
  kLeftMiddle2,
  kLeftMiddle3,
  kLeftPinky1,
  kLeftPinky2,
  kLeftPinky3,
  kLeftRing1,
  kLeftRing2,
  kLeftRing3,
  kLeftThumb1,
  kLeftThumb2,
  kLeftThumb3,
  kRightIndex1,
  kRightIndex2,
  kRightIndex3,
  kRightMiddle1,
  kRightMiddle2,
  kRightMiddle3,
  kRightPinky1,
  kRightPinky2,
  kRightPinky3,
  kRightRing1,
  kRightRing2,
  kRightRing3,
  kRightThumb1,
  kRightThumb2,
  kRightThumb3,
};

// Fingertips, as keypoint indices 55..64.
enum Fingertip : int {
  kLeftThumbTip = kNumJoints,
  kLeftIndexTip,
  kLeftMiddleTip,
  kLeftRingTip,
  kLeftPinkyTip,
  kRightThumbTip,
  kRightIndexTip,
  kRightMiddleTip,
  kRightRingTip,
  kRightPinkyTip,
};

// SMPL-X joint names ("pelvis", "left_hip", ...) then fingertip names ("left_thumb_tip", ...).
const std::array<std::string_view, kNumKeypoints>& keypoint_names();
// Parent of each keypoint; -1 for the pelvis. Fingertips hang off the distal finger joints.
// Every parent index is smaller than its child's.
const std::array<int, kNumKeypoints>& keypoint_parents();
// Index of the keypoint called `name`, or -1.
int find_keypoint(std::string_view name);

// The keypoint's mirror image across the body's sagittal plane (left <-> right); self for the
// midline joints.
const std::array<int, kNumKeypoints>& mirrored_keypoints();

// Depth in the tree (pelvis 0).
const std::array<int, kNumKeypoints>& keypoint_depths();

// The foot joints whose contact the motion features track: left/right ankle, left/right foot.
inline constexpr std::array<int, 4> kContactJoints = {kLeftAnkle, kRightAnkle, kLeftFoot,
                                                      kRightFoot};

}  // namespace fusion::body
