// The messages of the wire protocol (fusion.fbs) as plain value types: what the codec produces
// from a verified buffer and turns back into one. Nothing here knows about FlatBuffers.
//
// Conventions: right-handed, Y up, metres, microseconds; quaternions (x, y, z, w); SMPL-X
// rotations axis-angle in radians. All types are values: thread-compatible.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <string>
#include <variant>
#include <vector>

#include "core/eigen_arrays.h"
#include "core/fixed_vector.h"

namespace fusion::protocol {

// Tracked parts, as bit flags (fusion.fbs: Parts).
enum Part : uint32_t {
  kHead = 1u << 0,
  kLeftWrist = 1u << 1,
  kRightWrist = 1u << 2,
  kLeftFingertips = 1u << 3,
  kRightFingertips = 1u << 4,
  kLeftHandJoints = 1u << 5,
  kRightHandJoints = 1u << 6,
};
inline constexpr uint32_t kAllParts = (1u << 7) - 1;
inline constexpr uint32_t kFingertipParts = kLeftFingertips | kRightFingertips;
inline constexpr uint32_t kHandJointParts = kLeftHandJoints | kRightHandJoints;

inline constexpr int kNumFingertips = 10;    // left thumb..pinky, then right
inline constexpr int kNumOpenXrJoints = 26;  // XR_HAND_JOINT_PALM_EXT .. LITTLE_TIP
inline constexpr int kNumBodyJoints = 21;    // SMPL-X body_pose
inline constexpr int kNumHandJoints = 15;    // SMPL-X hand pose, per hand
inline constexpr int kNumKeypoints = 65;     // 55 SMPL-X joints then 10 fingertips

struct RigidPose {
  Eigen::Vector3f position = Eigen::Vector3f::Zero();
  Eigen::Quaternionf orientation = Eigen::Quaternionf::Identity();
};

enum class WireError : int32_t {
  kUnknown = 0,
  kBadMessage = 1,
  kUnauthorized = 2,
  kNoSession = 3,
  kOverloaded = 4,
  kInternal = 5,
};

struct SessionOpen {
  std::string client_name;
  std::string token;
  float body_height_m = 0;  // 0: the default body
  uint32_t inputs = 0;      // Part flags the client will send
  std::string session;      // WebSocket: the session to open or resume; empty: server assigns
};

// The furthest a tracker frame's predicted display time may lie after its timestamp: a
// headset predicts one to three frames ahead; more is a clock mix-up.
inline constexpr uint64_t kMaxLookAheadUs = 200'000;

struct TrackerFrame {
  uint64_t timestamp_us = 0;
  // When the app will show the answer (OpenXR's predictedDisplayTime); 0: at timestamp_us.
  // At most kMaxLookAheadUs after it.
  uint64_t predicted_display_time_us = 0;
  uint32_t sequence = 0;
  uint32_t valid = 0;  // Part flags present in this frame
  RigidPose head, left_wrist, right_wrist;
  // The fingertips when a fingertip part is valid, the hands' joints when a joint part is.
  std::array<Eigen::Vector3f, kNumFingertips> fingertips = zeros<Eigen::Vector3f, kNumFingertips>();
  std::array<RigidPose, kNumOpenXrJoints> left_hand{}, right_hand{};
};

struct Timings {
  uint64_t received_us = 0;  // server clock
  uint32_t correct_us = 0;
  uint32_t window_age_us = 0;
  uint32_t solve_us = 0;
  uint32_t steps = 0;
};

struct PoseFrame {
  std::string session;
  uint64_t timestamp_us = 0;
  uint32_t sequence = 0;
  Eigen::Vector3f translation = Eigen::Vector3f::Zero();
  Eigen::Vector3f global_orient = Eigen::Vector3f::Zero();
  std::array<Eigen::Vector3f, kNumBodyJoints> body_pose = zeros<Eigen::Vector3f, kNumBodyJoints>();
  Eigen::Vector3f jaw_pose = Eigen::Vector3f::Zero();
  Eigen::Vector3f leye_pose = Eigen::Vector3f::Zero();
  Eigen::Vector3f reye_pose = Eigen::Vector3f::Zero();
  std::array<Eigen::Vector3f, kNumHandJoints> left_hand_pose =
      zeros<Eigen::Vector3f, kNumHandJoints>();
  std::array<Eigen::Vector3f, kNumHandJoints> right_hand_pose =
      zeros<Eigen::Vector3f, kNumHandJoints>();
  // Inline, so that building an answer allocates nothing.
  FixedVector<Eigen::Vector3f, kNumKeypoints> joints;   // kNumKeypoints, or empty
  FixedVector<Eigen::Vector3f, kNumKeypoints> targets;  // the tracked points it was given
  Timings timings;
  float body_height_m = 0;       // the body's height, given at SessionOpen or estimated; 0 unknown
  uint64_t display_time_us = 0;  // the time the pose is for (the frame's display time or stamp)
};

struct ErrorMessage {
  WireError code = WireError::kUnknown;
  std::string text;
};

struct Close {
  std::string reason;
  bool reconnect = false;  // from the service: connect again (elsewhere) and reopen the session
};

struct Subscribe {
  std::vector<std::string> sessions;  // empty: every session
};

struct SessionInfo {
  std::string session;
  std::string client_name;
  uint32_t inputs = 0;
  uint64_t frames = 0;
  float body_height_m = 0;        // now
  bool height_estimated = false;  // from the tracking (SessionOpen gave none)
};

struct SessionList {
  std::vector<SessionInfo> sessions;
};

// Act out the service's contact plan `name` from delay_s after the newest tracker frame.
struct Action {
  std::string name;
  float delay_s = 0;
};
inline constexpr float kMaxActionDelayS = 10;

using Message = std::variant<SessionOpen, TrackerFrame, PoseFrame, ErrorMessage, Close, Subscribe,
                             SessionList, Action>;

// A pose frame's rotations as the 55 SMPL-X joints' axis-angles in SMPL-X order ([0] global,
// 1-21 body, 22 jaw, 23-24 eyes, 25-39 left hand, 40-54 right hand), and back: the one place that
// knows how the wire splits them.
inline constexpr int kNumSmplxJoints = 55;
inline std::array<Eigen::Vector3f, kNumSmplxJoints> joint_axis_angles(const PoseFrame& p) {
  std::array<Eigen::Vector3f, kNumSmplxJoints> aa;
  aa[0] = p.global_orient;
  for (int j = 0; j < kNumBodyJoints; ++j) aa[1 + j] = p.body_pose[j];
  aa[22] = p.jaw_pose;
  aa[23] = p.leye_pose;
  aa[24] = p.reye_pose;
  for (int j = 0; j < kNumHandJoints; ++j) {
    aa[25 + j] = p.left_hand_pose[j];
    aa[40 + j] = p.right_hand_pose[j];
  }
  return aa;
}
inline void set_joint_axis_angles(const std::array<Eigen::Vector3f, kNumSmplxJoints>& aa,
                                  PoseFrame* p) {
  p->global_orient = aa[0];
  for (int j = 0; j < kNumBodyJoints; ++j) p->body_pose[j] = aa[1 + j];
  p->jaw_pose = aa[22];
  p->leye_pose = aa[23];
  p->reye_pose = aa[24];
  for (int j = 0; j < kNumHandJoints; ++j) {
    p->left_hand_pose[j] = aa[25 + j];
    p->right_hand_pose[j] = aa[40 + j];
  }
}

// "SessionOpen", "TrackerFrame", ...
const char* message_name(const Message& message);

}  // namespace fusion::protocol

namespace fusion::protocol {

// ZeroMQ PUB topics are prefix matches, so every session's topic has the same length: its id
// padded with NUL bytes to kTopicBytes. Subscribe to pose_topic(id) for one session, "" for all.
inline constexpr size_t kTopicBytes = 32;
inline std::string pose_topic(const std::string& session) {
  std::string t = session.substr(0, kTopicBytes);
  t.resize(kTopicBytes, '\0');
  return t;
}

// The WebSocket subprotocol browsers and clients must name.
inline constexpr const char* kWebSocketProtocol = "fusion.v1";

}  // namespace fusion::protocol
