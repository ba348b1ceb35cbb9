// Object interaction (paper, section 4): the body follows a moving object with a grasp. A grasp
// is a set of hand keypoints (joints, fingertips) fixed in the object's frame from a grasp frame
// on; from then the object's trajectory carries them, and they become L_close targets for those
// keypoints. Before the grasp frame the hand approaches freely, and the rest of the body is the
// prior's. A grasp is the JSON an animator writes (metres, in the object's frame):
//
//   {"frame": 30, "points": {"right_wrist": [x, y, z], "right_index3": [x, y, z], ...}}
//
// or is taken from a capture at a chosen frame (grasp_from_points). Parsing names the file and
// the field; unknown keypoint names fail listing the closest ones.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <string>
#include <string_view>
#include <vector>

#include "body/body_model.h"
#include "core/status.h"
#include "dno/objectives.h"

namespace fusion::dno {

struct Grasp {
  int frame = 0;                       // first window frame the grasp holds on
  std::vector<int> keypoints;          // keypoint indices held (body/skeleton.h)
  std::vector<Eigen::Vector3d> local;  // their positions in the object's frame, metres
};

Result<Grasp> parse_grasp(std::string_view json, std::string_view source);
Result<Grasp> load_grasp(const std::string& path);
std::string grasp_json(const Grasp& grasp);

// A grasp from world positions of `keypoints` and the object's pose at the same instant.
Grasp grasp_from_points(int frame, const std::vector<int>& keypoints,
                        const std::vector<Eigen::Vector3d>& world, const Eigen::Isometry3d& object);

// The grasp's keypoints where `object` (its pose in the world) carries them.
std::vector<Eigen::Vector3d> held_positions(const Grasp& grasp, const Eigen::Isometry3d& object);

// How deep the deepest finger keypoint (finger joints and fingertips) of the given hands
// (0 left, 1 right) sits inside a body capsule away from its own arm, metres (0: none inside).
// keypoints: the 65 keypoint positions of one frame.
double finger_penetration_m(const body::BodyModel& body,
                            const std::array<Eigen::Vector3f, body::kNumKeypoints>& keypoints,
                            const std::vector<int>& hands);

// The prior terms, L_close on the grasp's keypoints at every frame from grasp.frame to the end of
// `object` (the object's pose per window frame, canonical frame), and self-penetration.
Task object_task(const std::vector<Eigen::Isometry3d>& object, const Grasp& grasp,
                 const body::BodyModel& body);

}  // namespace fusion::dno
