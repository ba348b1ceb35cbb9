// The per-frame path: a pose from the optimised window made to meet the newest tracker frame
// at once, without waiting for the optimiser. Analytic and allocation-free (a few microseconds):
//
//   1. the body slides so the head joint is where the headset says (horizontally; vertically
//      within max_lift_m: a viewer's head must be where it is, at the price of feet off the
//      floor when the window's body is taller or shorter);
//   2. the head joint takes the measured orientation;
//   3. each tracked arm reaches the measured wrist by two-bone IK (the elbow keeps its bending
//      plane), and the wrist takes the measured orientation; `arm_weight` blends from the window's
//      arm (0) to the IK arm (1), so regained hands ease in;
//   4. where full hand joints were sent, the finger joints take the measured rotations.
// plant_feet() then holds feet that stand on the floor where they stood (Session: foot_lock).
#pragma once

#include <array>
#include <span>

#include "body/body_model.h"
#include "body/kinematics.h"
#include "stream/observation.h"

namespace fusion::stream {

struct CorrectionParams {
  float max_lift_m = 0.30f;
};

body::Pose correct(const body::BodyModel& body, const body::Pose& base, const Observation& target,
                   const std::array<float, 2>& arm_weight, const CorrectionParams& params = {});

// A planted foot: the ankle held at a world position and rotation by two-bone IK on the leg
// (hip, knee, ankle; the knee keeps its bending plane); `weight` blends from the pose's leg (0)
// to the planted one (1), so a released foot eases back. Session decides when feet plant.
struct FootPlant {
  Eigen::Vector3f ankle = Eigen::Vector3f::Zero();
  Eigen::Matrix3f ankle_rotation = Eigen::Matrix3f::Identity();
  float weight = 0;
};
body::Pose plant_feet(const body::BodyModel& body, const body::Pose& pose,
                      const std::array<FootPlant, 2>& plants);

// A contact the per-frame path makes: sites a and b meet with `weight` (0..1). A site on a hand
// (wrist, fingers, fingertips) is brought to the other by moving that hand rigidly with its arm's
// two-bone IK; two hands meet halfway; sites that are on neither hand, or both on one hand, are
// left alone. Contacts are made in order, each hand by the first contact that moves it.
struct SiteContact {
  int a = 0, b = 0;
  float weight = 0;
};
body::Pose reach(const body::BodyModel& body, const body::Pose& pose,
                 std::span<const SiteContact> contacts, const CorrectionParams& params = {});

}  // namespace fusion::stream
