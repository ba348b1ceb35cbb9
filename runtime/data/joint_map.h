// Which joint of a BVH skeleton drives which SMPL-X joint.
//
// guess_joint_map() recognises the common namings by normalised name (case, '_', '-', '.', spaces
// and any "namespace:" prefix ignored): Bandai-Namco (Hips, Spine, Chest, UpperArm_L, ...),
// CMU / cgspeed (Hips, LeftUpLeg, LeftLeg, LeftFoot, LeftToeBase, Spine, Spine1, LeftShoulder,
// LeftArm, LeftForeArm, LeftHand, ...), Mixamo ("mixamorig:" names, fingers included) and
// LAFAN1 (LeftToe, Spine2, ...), the CMU release's extra joints (LHipJoint, LowerBack, Neck1,
// LeftFingerBase, LThumb: unmapped, looked through) and the MotionBuilder / Vicon family (Hips,
// Ab, Chest, LeftCollar, LeftShoulder = upper arm, LeftElbow, LeftWrist, LeftHip, LeftKnee,
// LeftAnkle, LeftToes). The spine is not matched by name: it is every joint on the
// path from the pelvis to the neck, however many there are.
//
// A JSON map file overrides the guess:
//   {"units_m": 0.01, "joints": {"left_hip": "Thigh.L", "left_foot": null, ...}}
// keys are SMPL-X joint names (body/skeleton.h), values source joint names or null (unmapped).
#pragma once

#include <array>
#include <string>
#include <string_view>
#include <vector>

#include "body/skeleton.h"
#include "core/status.h"
#include "data/bvh.h"

namespace fusion::data {

struct JointMap {
  std::string naming;                        // what recognised it, for reports
  std::array<int, body::kNumJoints> source;  // BVH joint per SMPL-X joint, -1 where none
  std::vector<int> spine;                    // BVH joints from pelvis to neck, bottom first
  double units_m = 0;                        // metres per file unit; 0: guess from the legs

  JointMap() { source.fill(-1); }
};

// The SMPL-X joints a body retarget cannot do without: pelvis, legs to the ankles, neck, head,
// collars, arms to the wrists (the spine separately: at least one joint).
const std::vector<int>& required_body_joints();

// Guesses the map from joint names. Fails, listing every required SMPL-X joint that found no
// source joint, when the skeleton is not recognised.
Result<JointMap> guess_joint_map(const BvhMotion& bvh, std::string_view file);

// The guess, overridden by a JSON map file; errors name the file and the offending key.
Result<JointMap> load_joint_map(const std::string& json_path, const BvhMotion& bvh,
                                std::string_view file);

// Normalised joint name: lower case, no separators, no namespace prefix ("mixamorig:Left_Arm" ->
// "leftarm").
std::string normalized_joint_name(std::string_view name);

}  // namespace fusion::data
