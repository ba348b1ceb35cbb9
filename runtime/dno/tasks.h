// Tasks built from a recorded window: what a tracker would observe of it, as DNO objectives.
//
//   keypoint tracking: positions of chosen keypoints (joints or fingertips) on every frame;
//   vr: what a headset with hand tracking delivers, head and both wrist poses (position and
//       orientation) and the 10 fingertip positions, every frame.
// Names: pelvis, head, left_wrist, right_wrist, left_foot, right_foot, all_joints, fingertips,
// vr. Every task also carries the prior terms (likelihood, decorrelation, foot, foot_height,
// smoothness) that a schedule weights.
#pragma once

#include <ATen/core/Tensor.h>

#include <string>
#include <vector>

#include "core/status.h"
#include "dno/objectives.h"
#include "motion/features.h"

namespace fusion::dno {

struct TaskSpec {
  std::string name;
  std::vector<int> positions;     // keypoints whose positions are observed
  std::vector<int> orientations;  // keypoints whose world rotations are observed
};

// The names above; an unknown name fails listing them.
Result<TaskSpec> task_spec(const std::string& name);
const std::vector<std::string>& task_names();

// Targets from a recorded window decoded in the canonical frame (B, N, 65, ...).
Task make_task(const TaskSpec& spec, const motion::Decoded& truth);

}  // namespace fusion::dno
