// Retargeting BVH motion onto the SMPL-X tree of a body model, through world space.
//
// Local BVH angles cannot be copied: skeletons differ in their rest pose (the Bandai-Namco rig's
// zero pose is a straight line, with joint orients baked into the angles). Instead each source
// joint gets a rest alignment A: the world rotation it would have if the source stood in SMPL-X's
// T-pose (Y up, facing +Z). At every frame the SMPL-X joint's world rotation is then
// G = W A^-1 (W the source joint's world rotation) and its local rotation G_parent^-1 G.
//
// A is fixed by two directions per joint: the bone towards the next mapped joint (matched to the
// body's rest bone), and a second axis: the left-right line of the hips or the collars, the
// index-pinky line of a hand, the bending axis of the knees and elbows (measured from the motion
// itself: the mean of thigh x shin, upper arm x forearm), or else the parent's alignment carried
// down (for BVH, a zero local rotation means "same frame as the parent"). The spine is spread:
// a source with one or two spine joints drives SMPL-X's three by sharing the lowest one's
// rotation out.
//
// Hand-only captures (ManipNet) go through the same machinery onto one SMPL-X hand; files in
// left-handed coordinates (Unity exports) are detected from the direction the fingers curl and
// reflected first. Thread-compatible.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "body/body_model.h"
#include "data/bvh.h"
#include "data/joint_map.h"
#include "data/sequence.h"

namespace fusion::data {

enum class UpAxis { kDetect, kY, kZ };

struct RetargetParams {
  double fps = 30;     // output frame rate; 0 keeps the source's
  double units_m = 0;  // metres per file unit; 0: the joint map's, else found from the height
  UpAxis up = UpAxis::kDetect;  // kDetect: Z when the first frame's spine points along Z
};

// "y", "z" or "detect" (for command-line flags); errors name the flag.
Result<UpAxis> parse_up_axis(std::string_view text, std::string_view flag);

// Source joint positions against the retargeted body's, per joint group, over every frame.
struct RetargetFidelity {
  struct Group {
    std::string name;
    int joints = 0;
    double mean_m = 0;
    double max_m = 0;
  };
  std::vector<Group> groups;  // legs, spine and head, arms, fingers (those present)
  double mean_m = 0;          // over every compared joint and frame
};

class Retargeter {
 public:
  // A body retarget: `map` from guess_joint_map() or load_joint_map(). `file` names the source
  // in errors.
  static Result<Retargeter> body(const BvhMotion& bvh, const JointMap& map,
                                 std::shared_ptr<const body::BodyModel> model,
                                 const RetargetParams& params, std::string_view file);
  // A hand-only retarget (ManipNet naming: WRIST, THUMB_CMC_FE, THUMB_CMC_AA, THUMB_MCP_FE,
  // THUMB_IP_FE, INDEX_MCP, INDEX_PIP_FE, INDEX_DIP_FE, ... PINKY_DIP_FE).
  static Result<Retargeter> hand(const BvhMotion& bvh, Side side,
                                 std::shared_ptr<const body::BodyModel> model,
                                 const RetargetParams& params, std::string_view file);

  // The SMPL-X pose of one source frame (hand retargets: the hand's wrist and fingers only).
  body::Pose pose(int frame) const;
  // Every frame, resampled to params.fps.
  Sequence sequence(std::string name, std::string source) const;
  HandClip hand_clip(std::string name, std::string source) const;

  // Compares the body's forward kinematics with the source's joint positions (metres, in the
  // SMPL-X world) at every source frame.
  RetargetFidelity fidelity() const;

  // A transform in the source file's world (its axes and units) in the SMPL-X world this
  // retarget maps it to: for objects captured with the same clock and axes (ManipNet objects).
  Eigen::Isometry3d to_smplx_world(const Eigen::Isometry3d& source) const;

  double units_m() const { return units_m_; }
  bool reflected() const { return reflect_.determinant() < 0; }
  bool z_up() const { return z_up_; }

 private:
  Retargeter(const BvhMotion& bvh, std::shared_ptr<const body::BodyModel> model);
  // Fills alignment_ and aligned_ (A of every driving BVH joint) from the bind pose and the
  // motion; errors name `file`.
  Status align(std::string_view file);
  // Source world transforms of one frame, reflected and turned Y-up, in metres.
  void source_world(int frame, std::vector<Eigen::Isometry3d>* out) const;
  // The SMPL-X world rotation of every joint at `frame`, from source world transforms.
  void world_rotations(const std::vector<Eigen::Isometry3d>& source,
                       std::array<Eigen::Matrix3d, body::kNumJoints>* out) const;

  // The stages of align().

  // One direction A matches: `source` in the BVH bind pose (SMPL-X world axes, file units) onto
  // `body` in the body's rest pose (metres); zero where there is none.
  struct DirectionPair {
    Eigen::Vector3d source = Eigen::Vector3d::Zero();
    Eigen::Vector3d body = Eigen::Vector3d::Zero();
  };
  // Per SMPL-X joint: its bending axis measured from the motion, unit, in its driver's frame.
  using HingeAxes = std::array<std::optional<Eigen::Vector3d>, body::kNumJoints>;
  // The BVH joint driving SMPL-X joint `j`; -1 where none drives it or `j` is a fingertip.
  int driver(int j) const;
  // Source file axes to SMPL-X world axes: the reflection, then the up axis.
  Eigen::Matrix3d to_world_axes() const;
  // BVH joint `b` from its ancestor `a` in the bind pose (zero rotations, every joint's frame the
  // root's): the sum of the offsets on the way down, in SMPL-X world axes, file units.
  Eigen::Vector3d bind_offset(int a, int b) const;
  // The hips', knees', shoulders' and elbows' axes: the mean over frames of upper x lower bone,
  // where it bends enough to tell (none for hand retargets).
  HingeAxes hinge_axes() const;
  // SMPL-X joint `j`'s bone towards the next driven joint down its chain; none where no driven
  // joint lies below its source at a distance.
  std::optional<DirectionPair> bone_to_driven_child(int j) const;
  // SMPL-X joint `j`'s bone where it has no driven child: the source's first child bone, else its
  // own offset, onto the body's bone from `j`. Errors (naming `file`) when the source has no bone.
  Result<DirectionPair> own_bone(int j, std::string_view file) const;
  // BVH joint `s` to the first of its first-child descendants not at its own place (bind pose,
  // SMPL-X world axes); zero where there is none.
  Eigen::Vector3d first_child_bone(int s) const;
  // SMPL-X joint `j`'s second direction: the left-right line of the hips, the collars or the
  // knuckles, or its hinge axis (onto the body's, across `primary_body`); zero where it has none.
  DirectionPair secondary_direction(int j, const Eigen::Vector3d& primary_body,
                                    const HingeAxes& hinges) const;
  // A of BVH joint `s`: from both directions where the secondary is usable, else the inherited
  // alignment swung onto the primary bone.
  Eigen::Matrix3d rest_alignment(int s, const DirectionPair& primary,
                                 const DirectionPair& secondary) const;
  // The alignment of BVH joint `s`'s nearest aligned ancestor; the identity where it has none.
  Eigen::Matrix3d inherited_alignment(int s) const;

  struct Driver {
    int source = -1;     // BVH joint whose world rotation this SMPL-X joint takes
    int spread_to = -1;  // or: a fraction of the rotation from the parent to this SMPL-X joint
    double fraction = 0;
  };

  const BvhMotion* bvh_;
  std::shared_ptr<const body::BodyModel> model_;
  std::array<Driver, body::kNumJoints> drivers_;
  std::vector<Eigen::Matrix3d> alignment_;  // per BVH joint: A (valid where aligned_)
  std::vector<bool> aligned_;
  Eigen::Matrix3d reflect_ = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d up_ = Eigen::Matrix3d::Identity();  // source axes to Y up
  bool z_up_ = false;
  double units_m_ = 1;
  double fps_ = 30;
  bool hand_only_ = false;
  Side side_ = Side::kRight;
};

}  // namespace fusion::data
