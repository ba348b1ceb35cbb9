// The IK-only baseline of the evaluation: no prior. Each frame is solved on its own by damped
// least squares (Levenberg-Marquardt with a numeric Jacobian on the Eigen forward kinematics)
// from the rest pose: the observed keypoint positions and rotations are matched by the global
// orientation and every joint above the hips; the legs stay at rest and the root is placed under
// the head (under the first observed point when the head is not observed), at the body's rest
// pelvis height. Each frame starts from the previous frame's solution. Thread-compatible.
#pragma once

#include <Eigen/Core>
#include <array>
#include <vector>

#include "body/body_model.h"
#include "body/kinematics.h"

namespace fusion::dno {

struct IkObservation {
  std::vector<int> positions;     // keypoints observed by position
  std::vector<int> orientations;  // keypoints observed by rotation
};

struct IkParams {
  int iterations = 10;
  double damping = 1e-3;
  double orientation_weight = 0.1;  // metres per unit of rotation-matrix difference
};

// Per frame: target positions (for `positions`, in order) and rotations (for `orientations`).
struct IkFrameTargets {
  std::vector<Eigen::Vector3f> positions;
  std::vector<Eigen::Matrix3f> rotations;
};

std::vector<body::Pose> solve_ik(const body::BodyModel& model, const IkObservation& observed,
                                 const std::vector<IkFrameTargets>& frames,
                                 const IkParams& params = {});

}  // namespace fusion::dno
