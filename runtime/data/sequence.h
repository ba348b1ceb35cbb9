// SMPL-X motion over time: what every body source (BVH, AMASS-style .npz) is turned into, and the
// finger articulation clips that hand-only sources give. Y up, metres, radians.
//
// The transforms here are the paper's curation primitives (section 3.1): mirroring about the
// body's sagittal plane, time reversal, and resampling. They assume the default body's symmetry
// (pelvis on x = 0, left and right sides mirror images). Values; thread-compatible.
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>
#include <string_view>
#include <vector>

#include "body/kinematics.h"
#include "body/skeleton.h"

namespace fusion::data {

// SMPL-X pose parameters, one body::Pose per frame.
struct Sequence {
  std::string name;    // the take's name (file stem); splits group windows by it
  std::string source;  // where it came from: a path, or "archive.tar.xz:member"
  double fps = 30;
  std::vector<body::Pose> frames;
  std::vector<float> betas;  // SMPL-X shape when the source had one (AMASS); else empty
  bool has_hands = false;    // fingers were captured (otherwise they are at rest)

  int num_frames() const { return static_cast<int>(frames.size()); }
};

enum class Side { kLeft, kRight };

// Local rotations of one hand's 15 finger joints over time (SMPL-X order: index1..3, middle1..3,
// pinky1..3, ring1..3, thumb1..3), axis-angle. The wrist is not part of a clip: when a clip is
// merged into a body, the body keeps its own wrist.
struct HandClip {
  using Fingers = std::array<Eigen::Vector3f, body::kNumHandJoints>;
  std::string name;
  std::string source;
  double fps = 30;
  Side side = Side::kRight;
  std::vector<Fingers> frames;

  int num_frames() const { return static_cast<int>(frames.size()); }
};

// The side of a hand-only capture from its file name, whose stem ends in "left hand" or "right
// hand" in any case and spelling ("leftHand.bvh", "take2_Right_Hand.bvh"); false otherwise.
bool hand_file_side(std::string_view filename, Side* side);

// First SMPL-X joint of a hand (kLeftIndex1 or kRightIndex1).
inline int first_finger_joint(Side side) {
  return side == Side::kLeft ? body::kLeftIndex1 : body::kRightIndex1;
}

// A rotation's mirror image across the x = 0 plane: axis-angle (x, y, z) -> (x, -y, -z).
inline Eigen::Vector3f mirror_axis_angle(const Eigen::Vector3f& aa) {
  return {aa.x(), -aa.y(), -aa.z()};
}

// Left and right swapped, rotations and translation mirrored across x = 0. mirror(mirror(s)) == s.
Sequence mirrored(const Sequence& sequence);
// A left hand's articulation as a right hand's, and back. mirrored(mirrored(c)) == c.
HandClip mirrored(const HandClip& clip);

// Frames in reverse order. Applied twice it is the identity.
Sequence time_reversed(const Sequence& sequence);
HandClip time_reversed(const HandClip& clip);

// Frames [start, start + frames) of a sequence; frames before its start or past its end hold its
// first or last frame (padding).
Sequence window_of(const Sequence& sequence, int start, int frames);

// Resampled to `fps`: rotations by quaternion slerp, translation linearly, between the two
// nearest source frames. Rates within 0.01% count as equal (BVH frame times are rounded): the
// frames are kept and the rate set to `fps`.
Sequence resampled(const Sequence& sequence, double fps);
HandClip resampled(const HandClip& clip, double fps);

}  // namespace fusion::data
