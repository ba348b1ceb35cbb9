// Motion quality figures used by reports (fusion-sample, evaluation).
//
// foot_skating_ratio: the share of frame steps (t -> t+1) on which a foot (SMPL-X joints 10, 11)
//   below 5 cm above the floor at t moves more than 2.5 cm horizontally.
// position_consistency_m: mean distance between the joint positions a feature window states
//   (block [339, 504): relative to the pelvis, heading frame) and forward kinematics of the
//   rotations it states; 0 for a window encoded from real motion.
#pragma once

#include <ATen/core/Tensor.h>

#include <vector>

#include "body/kinematics_torch.h"

namespace fusion::motion {

// A foot (joint 10 or 11) at most this high above the floor may skate: the height both skating
// measures below and the data tools' "foot low" share use.
inline constexpr double kFootLowM = 0.05;

struct SkatingParams {
  double floor_height_m = 0;
  double max_height_m = kFootLowM;
  double min_slide_m = 0.025;  // per frame
};

// positions (T, 65, 3), world, Y up.
double foot_skating_ratio(const at::Tensor& positions, const SkatingParams& params = {});

// features (T, 508), denormalised.
double position_consistency_m(const body::TorchBody& body, const at::Tensor& features);

// Skating as DESIGN.md defines it wherever an issue says "skating": feet (joints 10, 11); a
// frame step skates when the foot is below 5 cm at t and t+1 and its horizontal speed exceeds
// 0.5 m/s both at t and as a 5-frame centred average; ratio = skating steps / (T - 1).
double skating_ratio(const at::Tensor& positions, double fps, double floor_height_m = 0);

// Mean jerk (third finite difference times fps^3) of joints (T, J, 3), m/s^3; 0 when T < 4.
double jitter(const at::Tensor& joints, double fps);

// A predicted window against the recorded one (both (T, 65, 3), the same frame), the paper's
// tracking figures at the observed keypoints plus whole-body errors.
struct WindowErrors {
  double avg_error_cm = 0;                    // mean distance at the observed locations
  double loc_fail[3] = {0, 0, 0};             // share of observed locations beyond 50, 10, 5 cm
  bool traj_fail[3] = {false, false, false};  // any location beyond 50, 10, 5 cm
  double mpjpe_cm = 0;                        // all 55 joints
  double mpjpe_body_cm = 0;                   // the 22 body joints (0-21)
  double mpjpe_lower_cm = 0;                  // hips, knees, ankles, feet
  double mpjpe_hands_cm = 0;                  // finger joints relative to their wrist
  double mpjve_cm_s = 0;                      // joint velocity error
  double jitter = 0;                          // mean jerk of the predicted joints, m/s^3
  double skating_ratio = 0;                   // of the prediction
};
inline constexpr double kTrackingThresholdsCm[3] = {50, 10, 5};

// How far decoded windows lie from the truth, both (B, T, 508) denormalised features decoded in
// their canonical frame: the reconstruction curve's figures.
struct ReconstructionErrors {
  double mpjpe_cm = 0;          // all 55 joints
  double body_mpjpe_cm = 0;     // the 22 body joints (0-21), the sparse-VR papers' figure
  double root_relative_cm = 0;  // all 55 joints, each frame's pelvis subtracted
  double last_frame_cm = 0;     // all 55 joints on the window's last frame
};
ReconstructionErrors reconstruction_errors(const body::TorchBody& body, const at::Tensor& predicted,
                                           const at::Tensor& truth);

WindowErrors window_errors(const at::Tensor& predicted, const at::Tensor& truth,
                           const std::vector<int>& observed, double fps);

}  // namespace fusion::motion
