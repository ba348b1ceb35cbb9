#include "stream/correction.h"

#include <algorithm>
#include <cmath>

#include "body/skeleton.h"
#include "core/rotation.h"

namespace fusion::stream {
namespace {

using namespace body;
using Eigen::AngleAxisf;
using Eigen::Matrix3f;
using Eigen::Quaternionf;
using Eigen::Vector3f;

Matrix3f local_rotation(const Pose& pose, int joint) {
  return axis_angle_to_matrix<float>(pose.axis_angle[joint]);
}

// Sets `joint`'s local rotation so that its world rotation becomes `world`.
void set_world_rotation(Pose* pose, const FkFrame& fk, int joint, const Matrix3f& world) {
  const int parent = keypoint_parents()[joint];
  const Matrix3f local = parent < 0 ? world : Matrix3f(fk.rotations[parent].transpose() * world);
  pose->axis_angle[joint] = matrix_to_axis_angle<float>(local);
}

// Applies a world-space rotation `delta` to `joint` (its children follow).
void rotate_world(Pose* pose, const FkFrame& fk, int joint, const Matrix3f& delta) {
  set_world_rotation(pose, fk, joint, delta * fk.rotations[joint]);
}

Matrix3f rotation_between(const Vector3f& from, const Vector3f& to) {
  return Quaternionf::FromTwoVectors(from, to).toRotationMatrix();
}

// Two-bone IK on the chain shoulder-elbow-wrist (or hip-knee-ankle): the end reaches `target`
// (as near as the chain's length allows), the middle joint keeps its bending plane, and the end
// takes `target_rotation` in the world. A straight chain bends about `straight_axis` (in the
// top joint's frame).
void reach_chain(const BodyModel& body, Pose* pose, FkFrame* fk, int shoulder, int elbow, int wrist,
                 const Vector3f& target, const Matrix3f& target_rotation,
                 const Vector3f& straight_axis) {
  const Vector3f s = fk->positions[shoulder], e = fk->positions[elbow], w = fk->positions[wrist];
  const float a = (e - s).norm(), b = (w - e).norm();
  const float d = std::clamp((target - s).norm(), std::abs(a - b) + 1e-4f, a + b - 1e-4f);
  // Elbow: from its current interior angle to the one that spans d, about its bending axis.
  Vector3f axis = (s - e).cross(w - e);
  if (axis.squaredNorm() < 1e-10f) axis = fk->rotations[shoulder] * straight_axis;
  axis.normalize();
  const float current =
      std::acos(std::clamp((s - e).normalized().dot((w - e).normalized()), -1.f, 1.f));
  const float wanted = std::acos(std::clamp((a * a + b * b - d * d) / (2 * a * b), -1.f, 1.f));
  rotate_world(pose, *fk, elbow, Matrix3f(AngleAxisf(wanted - current, axis)));
  forward_kinematics(body, *pose, fk);
  // Shoulder: swing the whole arm so the wrist lies on the line to the target.
  rotate_world(pose, *fk, shoulder, rotation_between(fk->positions[wrist] - s, target - s));
  forward_kinematics(body, *pose, fk);
  set_world_rotation(pose, *fk, wrist, target_rotation);
}

void reach(const BodyModel& body, Pose* pose, FkFrame* fk, int side, const Vector3f& target,
           const Matrix3f& target_rotation) {
  reach_chain(body, pose, fk, side == 0 ? kLeftShoulder : kRightShoulder,
              side == 0 ? kLeftElbow : kRightElbow, side == 0 ? kLeftWrist : kRightWrist, target,
              target_rotation, Vector3f::UnitY());
}

// Slerps the local rotations of `joints` from `from` to `to` by `weight`, into `to`.
void blend_joints(const Pose& from, Pose* to, std::span<const int> joints, float weight) {
  for (int j : joints) {
    const Quaternionf q0(local_rotation(from, j)), q1(local_rotation(*to, j));
    to->axis_angle[j] =
        matrix_to_axis_angle<float>(Matrix3f(q0.slerp(weight, q1).toRotationMatrix()));
  }
}

// Cyclic coordinate descent on each finger, distal joint first, towards the measured tips.
void reach_fingertips(const BodyModel& body, Pose* pose, FkFrame* fk, int side,
                      const Observation& target) {
  // First joint of each finger, in fingertip order (thumb, index, middle, ring, pinky).
  constexpr int kFirst[5] = {12, 0, 3, 9, 6};
  const int hand = side == 0 ? kLeftIndex1 : kRightIndex1;
  for (int iteration = 0; iteration < 2; ++iteration) {
    for (int j = 2; j >= 0; --j) {
      forward_kinematics(body, *pose, fk);
      for (int f = 0; f < 5; ++f) {
        const int joint = hand + kFirst[f] + j;
        const int tip = kNumJoints + 5 * side + f;
        const Vector3f from = fk->positions[tip] - fk->positions[joint];
        const Vector3f to = target.fingertips[5 * side + f] - fk->positions[joint];
        if (from.squaredNorm() < 1e-8f || to.squaredNorm() < 1e-8f) continue;
        rotate_world(pose, *fk, joint, rotation_between(from, to));
      }
    }
  }
}

}  // namespace

Pose correct(const BodyModel& body, const Pose& base, const Observation& target,
             const std::array<float, 2>& arm_weight, const CorrectionParams& params) {
  Pose pose = base;
  FkFrame fk;
  forward_kinematics(body, pose, &fk);
  if (target.parts & kPartHead) {
    Vector3f shift = target.head - fk.positions[kHead];
    shift.y() = std::clamp(shift.y(), -params.max_lift_m, params.max_lift_m);
    pose.translation += shift;
    forward_kinematics(body, pose, &fk);
    set_world_rotation(&pose, fk, kHead, target.head_rotation);
  }
  for (int side = 0; side < 2; ++side) {
    const float weight = std::clamp(arm_weight[side], 0.0f, 1.0f);
    if (!(target.parts & wrist_part(side)) || weight <= 0) continue;
    const Pose before = pose;
    forward_kinematics(body, pose, &fk);
    reach(body, &pose, &fk, side, target.wrist[side], target.wrist_rotation[side]);
    if (weight < 1) {
      const int arm[3] = {side == 0 ? kLeftShoulder : kRightShoulder,
                          side == 0 ? kLeftElbow : kRightElbow,
                          side == 0 ? kLeftWrist : kRightWrist};
      blend_joints(before, &pose, arm, weight);
    }
    if (!(target.parts & hand_joint_part(side))) {
      if (target.parts & fingertip_part(side)) reach_fingertips(body, &pose, &fk, side, target);
      continue;
    }
    forward_kinematics(body, pose, &fk);
    const int first = side == 0 ? kLeftIndex1 : kRightIndex1;
    // Parents come before children in the SMPL-X order, so each parent's world rotation is
    // already the measured one when its child is set.
    for (int f = 0; f < kNumHandJoints; ++f) {
      const int joint = first + f;
      const int parent = keypoint_parents()[joint];
      const Matrix3f parent_world = parent == static_cast<int>(side == 0 ? kLeftWrist : kRightWrist)
                                        ? target.wrist_rotation[side]
                                        : target.fingers[side][parent - first];
      pose.axis_angle[joint] =
          matrix_to_axis_angle<float>(Matrix3f(parent_world.transpose() * target.fingers[side][f]));
    }
  }
  return pose;
}

namespace {

// The side whose hand carries keypoint k (its wrist, finger joints or fingertips), else -1.
int hand_side(int k) {
  for (int side = 0; side < 2; ++side) {
    const int wrist = side == 0 ? body::kLeftWrist : body::kRightWrist;
    const int first = side == 0 ? body::kLeftIndex1 : body::kRightIndex1;
    const int tips = side == 0 ? body::kLeftThumbTip : body::kRightThumbTip;
    if (k == wrist || (k >= first && k < first + body::kNumHandJoints) ||
        (k >= tips && k < tips + 5))
      return side;
  }
  return -1;
}

}  // namespace

body::Pose plant_feet(const body::BodyModel& body, const body::Pose& pose,
                      const std::array<FootPlant, 2>& plants) {
  body::Pose out = pose;
  body::FkFrame fk;
  for (int side = 0; side < 2; ++side) {
    const FootPlant& plant = plants[static_cast<size_t>(side)];
    const float weight = std::clamp(plant.weight, 0.0f, 1.0f);
    if (weight <= 0) continue;
    const int leg[3] = {side == 0 ? kLeftHip : kRightHip, side == 0 ? kLeftKnee : kRightKnee,
                        side == 0 ? kLeftAnkle : kRightAnkle};
    const body::Pose before = out;
    body::forward_kinematics(body, out, &fk);
    // A straight leg bends its knee forward: about the hip's lateral axis, as a forward-bent
    // knee's plane gives (-x in SMPL-X's frame, which faces +z with +x to the left).
    reach_chain(body, &out, &fk, leg[0], leg[1], leg[2], plant.ankle, plant.ankle_rotation,
                -Vector3f::UnitX());
    if (weight < 1) blend_joints(before, &out, leg, weight);
  }
  return out;
}

body::Pose reach(const body::BodyModel& body, const body::Pose& pose,
                 std::span<const SiteContact> contacts, const CorrectionParams& params) {
  body::Pose out = pose;
  body::FkFrame fk;
  // A site's partner may sit on the other arm (crossed arms): moving that arm moves it, so a few
  // passes let both settle.
  for (int pass = 0; pass < 3; ++pass) {
    std::array<bool, 2> moved{};
    for (const SiteContact& contact : contacts) {
      if (contact.weight <= 0) continue;
      const auto& sites = body.contact_sites();
      const body::ContactSite& sa = sites[static_cast<size_t>(contact.a)];
      const body::ContactSite& sb = sites[static_cast<size_t>(contact.b)];
      const int side_a = hand_side(sa.joint), side_b = hand_side(sb.joint);
      if ((side_a < 0 && side_b < 0) || side_a == side_b) continue;  // no hand, or one hand
      if ((side_a >= 0 && moved[static_cast<size_t>(side_a)]) ||
          (side_b >= 0 && moved[static_cast<size_t>(side_b)]))
        continue;
      body::forward_kinematics(body, out, &fk);
      const Vector3f a = fk.positions[sa.joint] + fk.rotations[sa.joint] * sa.offset;
      const Vector3f b = fk.positions[sb.joint] + fk.rotations[sb.joint] * sb.offset;
      Observation target;
      std::array<float, 2> weight{};
      auto move = [&](int side, const Vector3f& shift) {
        const int wrist = side == 0 ? body::kLeftWrist : body::kRightWrist;
        target.parts |= wrist_part(side);
        target.wrist[static_cast<size_t>(side)] = fk.positions[wrist] + shift;
        target.wrist_rotation[static_cast<size_t>(side)] = fk.rotations[wrist];
        weight[static_cast<size_t>(side)] = contact.weight;
        moved[static_cast<size_t>(side)] = true;
      };
      if (side_a >= 0 && side_b >= 0) {
        const Vector3f middle = 0.5f * (a + b);
        move(side_a, middle - a);
        move(side_b, middle - b);
      } else if (side_a >= 0) {
        move(side_a, b - a);
      } else {
        move(side_b, a - b);
      }
      out = correct(body, out, target, weight, params);
    }
  }
  return out;
}

}  // namespace fusion::stream
