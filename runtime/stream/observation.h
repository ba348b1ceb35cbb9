// What a session receives, and the buffer the sliding window reads its targets from.
//
// TrackerInput is a tracker frame as the headset reports it (OpenXR conventions, the user's
// size, world frame, client timestamps). Observation is the same instant in the model's terms:
// SMPL-X joint positions and world rotations of the default body's size (divided by the session's
// scale), with fingertips and wrists filled from full hand joints where those came instead.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <deque>

#include "body/body_model.h"
#include "body/kinematics.h"
#include "core/eigen_arrays.h"
#include "stream/xr.h"

namespace fusion::stream {

// Tracked parts as bit flags; the same values as the wire protocol's Parts.
enum Part : uint32_t {
  kPartHead = 1u << 0,
  kPartLeftWrist = 1u << 1,
  kPartRightWrist = 1u << 2,
  kPartLeftFingertips = 1u << 3,
  kPartRightFingertips = 1u << 4,
  kPartLeftHandJoints = 1u << 5,
  kPartRightHandJoints = 1u << 6,
};

inline uint32_t wrist_part(int side) { return side == 0 ? kPartLeftWrist : kPartRightWrist; }
inline uint32_t fingertip_part(int side) {
  return side == 0 ? kPartLeftFingertips : kPartRightFingertips;
}
inline uint32_t hand_joint_part(int side) {
  return side == 0 ? kPartLeftHandJoints : kPartRightHandJoints;
}

struct TrackerInput {
  int64_t time_us = 0;
  // When the app will show the answer (OpenXR's predicted display time); 0: at time_us.
  int64_t display_time_us = 0;
  uint32_t parts = 0;
  Eigen::Vector3f view_position = Eigen::Vector3f::Zero();
  Eigen::Quaternionf view_orientation = Eigen::Quaternionf::Identity();
  // [0] left, [1] right (XR wrist joint)
  std::array<Eigen::Vector3f, 2> wrist_position = zeros<Eigen::Vector3f, 2>();
  std::array<Eigen::Quaternionf, 2> wrist_orientation = identities<Eigen::Quaternionf, 2>();
  // left thumb..pinky, then right
  std::array<Eigen::Vector3f, 10> fingertips = zeros<Eigen::Vector3f, 10>();
  std::array<std::array<Eigen::Vector3f, kNumXrHandJoints>, 2> hand_positions{
      zeros<Eigen::Vector3f, kNumXrHandJoints>(), zeros<Eigen::Vector3f, kNumXrHandJoints>()};
  std::array<std::array<Eigen::Quaternionf, kNumXrHandJoints>, 2> hand_orientations{
      identities<Eigen::Quaternionf, kNumXrHandJoints>(),
      identities<Eigen::Quaternionf, kNumXrHandJoints>()};
};

struct Observation {
  int64_t time_us = 0;
  uint32_t parts = 0;  // kPartHead, kLeft/RightWrist, kLeft/RightFingertips, kLeft/RightHandJoints
  Eigen::Vector3f head = Eigen::Vector3f::Zero();  // SMPL-X head joint
  Eigen::Matrix3f head_rotation = Eigen::Matrix3f::Identity();
  std::array<Eigen::Vector3f, 2> wrist = zeros<Eigen::Vector3f, 2>();
  std::array<Eigen::Matrix3f, 2> wrist_rotation{Eigen::Matrix3f::Identity(),
                                                Eigen::Matrix3f::Identity()};
  std::array<Eigen::Vector3f, 10> fingertips = zeros<Eigen::Vector3f, 10>();
  // World rotations of the 15 finger joints per hand (SMPL-X order: index, middle, pinky, ring,
  // thumb; 3 each), when that hand's joints were sent.
  std::array<std::array<Eigen::Matrix3f, 15>, 2> fingers{identities<Eigen::Matrix3f, 15>(),
                                                         identities<Eigen::Matrix3f, 15>()};
};

// scale: the user's height over the default body's (positions are divided by it).
Observation to_observation(const TrackerInput& input, const body::BodyModel& body, float scale);

// An observation at the user's size (to_observation at scale 1) at the default body's: its
// positions divided by scale, the head from the view divided by it (the eye offset is the
// default body's at either size). to_observation(in, body, s) is at_model_size(
// to_observation(in, body, 1), body, s).
Observation at_model_size(Observation o, const body::BodyModel& body, float scale);

// `now` carried on to `to_us` at the velocity it had since `before` (an earlier observation of
// the same trackers): positions linearly, the head's and wrists' rotations at their angular
// velocity. A part `before` lacks is held; the finger joints' rotations are held.
Observation extrapolated(const Observation& now, const Observation& before, int64_t to_us);

// What a headset would report of a body at one instant (the inverse of to_observation): the
// view pose from the head joint, the wrist poses, the fingertips and, when `parts` asks for
// them, the 26 XR joints of each hand (metacarpals and palm placed between wrist and proximal
// joints with the wrist's rotation). Positions scaled by `scale`.
TrackerInput tracker_input(const body::BodyModel& body, const body::FkFrame& fk, uint32_t parts,
                           int64_t time_us, float scale = 1.0f);

// Observations of the last few seconds, in time order. Thread-compatible.
class ObservationBuffer {
 public:
  explicit ObservationBuffer(int64_t keep_us) : keep_us_(keep_us) {}

  // Appends (an observation older than the newest is dropped: false) and forgets what is older
  // than keep_us before it.
  bool push(const Observation& o);
  bool empty() const { return buffer_.empty(); }
  void clear() { buffer_.clear(); }
  const Observation& newest() const { return buffer_.back(); }
  const Observation& oldest() const { return buffer_.front(); }

  // The observation at time t: positions interpolated linearly and rotations spherically between
  // the observations around t that hold each part, when they are at most max_gap_us apart; a
  // part with none close enough is absent from the result's parts. Hand joints are not
  // interpolated (they are used by the per-frame path only).
  Observation sample(int64_t t, int64_t max_gap_us) const;

 private:
  int64_t keep_us_;
  std::deque<Observation> buffer_;
};

}  // namespace fusion::stream
