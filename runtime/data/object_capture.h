// Objects and the hands that handle them: an object's 6-DoF trajectory (the root channels of a
// BVH file, as in the ManipNet captures, or JSON), and a ManipNet session (the object plus both
// captured hands on the same clock) as SMPL-X world keypoints, the reference of the object task.
//
// ManipNet's world is a table's: hands at 0.3-0.6 m, no body. place_scene() puts a standing body
// behind the hands: at the origin facing +Z, the session's first-frame hands (resting on the
// table) centred `forward_m` in front of the pelvis at `hands_height_m`, the left hand to the
// body's left. Thread-compatible.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <string>
#include <vector>

#include "body/body_model.h"
#include "core/status.h"

namespace fusion::data {

struct ObjectTrajectory {
  std::string name;
  double fps = 30;
  std::vector<Eigen::Isometry3d> poses;  // object frame -> SMPL-X world (Y up, metres)
};

// The trajectory in `path`: a BVH file whose root has position and rotation channels
// (`units_m` metres per file unit; ManipNet's are decimetres, 0.1), or JSON
//   {"fps": 30, "poses": [{"position": [x, y, z], "rotation": [w, x, y, z]}, ...]}
// in metres, Y up. Resampled to `fps`. Errors name the file and, for JSON, the field.
Result<ObjectTrajectory> load_object_trajectory(const std::string& path, double units_m,
                                                double fps);

// Hand keypoints of a capture: per hand, the wrist, its 15 finger joints and 5 fingertips.
inline constexpr int kHandKeypoints = 1 + body::kNumHandJoints + 5;
// The keypoint indices (body/skeleton.h) of one hand's kHandKeypoints, wrist first.
std::array<int, kHandKeypoints> hand_keypoints(bool left);

struct ObjectCapture {
  std::string name;  // the session folder's name ("cup1")
  ObjectTrajectory object;
  // Per frame, both hands' keypoints (left then right, in hand_keypoints() order), SMPL-X world:
  // the captured fingers retargeted onto the body's hand and hung from the captured wrist.
  std::vector<std::array<Eigen::Vector3d, 2 * kHandKeypoints>> hands;
};

// A ManipNet session folder: leftHand.bvh, rightHand.bvh and one other .bvh, the object.
Result<ObjectCapture> load_object_capture(const std::string& dir,
                                          std::shared_ptr<const body::BodyModel> model, double fps);

struct ScenePlacement {
  double forward_m = 0.35;      // hands' midpoint in front of the pelvis
  double hands_height_m = 0.9;  // hands' midpoint above the floor
};
// The rigid transform (a turn about Y and a shift) that places the capture before the body.
Eigen::Isometry3d place_scene(const ObjectCapture& capture, const ScenePlacement& placement = {});
// The capture moved by `placement` (object poses and hands).
ObjectCapture transformed(const ObjectCapture& capture, const Eigen::Isometry3d& placement);

}  // namespace fusion::data
