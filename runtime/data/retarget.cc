#include "data/retarget.h"

#include <algorithm>
#include <cmath>
#include <iterator>

#include "core/rotation.h"
#include "core/strings.h"

namespace fusion::data {
namespace {

using namespace body;
using Eigen::Matrix3d;
using Eigen::Vector3d;

// SMPL-X joint whose bone a joint's rest direction follows; -1 for the joints that end a chain.
int primary_child(int j) {
  switch (j) {
    case kPelvis:
      return kSpine1;
    case kSpine1:
      return kSpine2;
    case kSpine2:
      return kSpine3;
    case kSpine3:
      return kNeck;
    case kNeck:
      return kHead;
    case kLeftWrist:
      return kLeftMiddle1;
    case kRightWrist:
      return kRightMiddle1;
    case kLeftHip:
    case kRightHip:
    case kLeftKnee:
    case kRightKnee:
    case kLeftAnkle:
    case kRightAnkle:
    case kLeftCollar:
    case kRightCollar:
      return j + 3;  // legs and collars: SMPL-X numbers the next joint three further on
    case kLeftShoulder:
    case kRightShoulder:
    case kLeftElbow:
    case kRightElbow:
      return j + 2;
    default:
      break;
  }
  if (j >= kLeftIndex1) {
    const int k = (j - kLeftIndex1) % 3;
    if (k < 2) return j + 1;
    // Distal joints: their fingertip.
    static constexpr int kTipOf[] = {1, 2, 4, 3, 0};  // index, middle, pinky, ring, thumb
    const int finger = ((j - kLeftIndex1) / 3) % 5;
    const bool left = j < kRightIndex1;
    return (left ? kLeftThumbTip : kRightThumbTip) + kTipOf[finger];
  }
  return -1;
}

// Rotation taking the frame (u, v) to (d, e): u onto d exactly, v onto e as nearly as it can.
Matrix3d two_vector_alignment(const Vector3d& u, const Vector3d& v, const Vector3d& d,
                              const Vector3d& e) {
  auto frame = [](const Vector3d& a, const Vector3d& b) {
    const Vector3d x = a.normalized();
    const Vector3d y = (b - b.dot(x) * x).normalized();
    Matrix3d m;
    m << x, y, x.cross(y);
    return m;
  };
  return frame(d, e) * frame(u, v).transpose();
}

// The smallest rotation taking direction a onto direction b.
Matrix3d swing(const Vector3d& a, const Vector3d& b) {
  return Eigen::Quaterniond::FromTwoVectors(a, b).toRotationMatrix();
}

Vector3d rest(const BodyModel& model, int k) { return model.rest_positions()[k].cast<double>(); }

// Common metres-per-unit scales: metres, decimetres, centimetres, millimetres, inches.
constexpr double kUnits[] = {1.0, 0.1, 0.01, 0.001, 0.0254};

// Metres per file unit from a source length and the body's: a common unit when the ratio is
// within a factor 1.5 of one (people from 1.2 to 2.6 m tall keep their file's centimetres),
// else the ratio itself (CMU's release is in about 1/0.45 inch, 0.0564 m, between inches and
// decimetres).
double guess_units(double source_length, double body_length_m) {
  if (!(source_length > 0)) return 1;  // a skeleton of no size: leave the file's numbers alone
  const double ratio = body_length_m / source_length;
  double best = ratio, best_error = std::log(1.5);
  for (double u : kUnits) {
    const double error = std::abs(std::log(ratio / u));
    if (error < best_error) best = u, best_error = error;
  }
  return best;
}

// Bones shorter than this (file units) have no direction.
constexpr double kZeroBone = 1e-6;

// Bones within this angle of the body's rest bones count as a T-pose.
constexpr double kTPoseTolerance = 3 * M_PI / 180;

// The knees and elbows, as the SMPL-X joints above, at and below each.
struct Hinge {
  int top, mid, bottom;
};
constexpr Hinge kHinges[] = {{kLeftHip, kLeftKnee, kLeftAnkle},
                             {kRightHip, kRightKnee, kRightAnkle},
                             {kLeftShoulder, kLeftElbow, kLeftWrist},
                             {kRightShoulder, kRightElbow, kRightWrist}};

}  // namespace

Result<UpAxis> parse_up_axis(std::string_view text, std::string_view flag) {
  if (text == "y") return UpAxis::kY;
  if (text == "z") return UpAxis::kZ;
  if (text == "detect") return UpAxis::kDetect;
  return Status::error(ErrorCode::kInvalidArgument,
                       cat(flag, " '", text, "': expected y, z or detect"));
}

Retargeter::Retargeter(const BvhMotion& bvh, std::shared_ptr<const BodyModel> model)
    : bvh_(&bvh),
      model_(std::move(model)),
      alignment_(bvh.joints().size(), Matrix3d::Identity()),
      aligned_(bvh.joints().size(), false) {}

Result<Retargeter> Retargeter::body(const BvhMotion& bvh, const JointMap& map,
                                    std::shared_ptr<const BodyModel> model,
                                    const RetargetParams& params, std::string_view file) {
  if (bvh.num_frames() < 1)
    return Status::error(ErrorCode::kInvalidArgument, cat(file, ": no frames"));
  Retargeter r(bvh, std::move(model));
  r.fps_ = params.fps;
  for (int j = 0; j < kNumJoints; ++j) r.drivers_[j].source = map.source[j];
  // The spine: every source joint between pelvis and neck, spread over spine1..3.
  const auto& s = map.spine;
  const int n = static_cast<int>(s.size());
  if (n >= 3) {
    r.drivers_[kSpine1].source = s[0];
    r.drivers_[kSpine2].source = s[n - 2];
    r.drivers_[kSpine3].source = s[n - 1];
  } else if (n == 2) {
    r.drivers_[kSpine1] = {-1, kSpine2, 0.5};
    r.drivers_[kSpine2].source = s[0];
    r.drivers_[kSpine3].source = s[1];
  } else if (n == 1) {
    // Thirds: spine1 a third of the way from the pelvis, spine2 half of the rest from spine1.
    r.drivers_[kSpine1] = {-1, kSpine3, 1.0 / 3};
    r.drivers_[kSpine2] = {-1, kSpine3, 0.5};
    r.drivers_[kSpine3].source = s[0];
  }

  // Units: the caller's, the map's, or found from the skeleton's height: its legs (hip to
  // ankle) and trunk (pelvis to head, through however many spine joints) against the body's.
  const auto& joints = bvh.joints();
  auto chain = [&](int top, int bottom) {  // bone lengths from source joint bottom up to top
    double sum = 0;
    for (int k = bottom; k >= 0 && k != top; k = joints[static_cast<size_t>(k)].parent)
      sum += joints[static_cast<size_t>(k)].offset.norm();
    return sum;
  };
  const double source_height = chain(map.source[kLeftHip], map.source[kLeftAnkle]) +
                               chain(map.source[kPelvis], map.source[kHead]);
  auto bone = [&](int a, int b) { return (rest(*r.model_, a) - rest(*r.model_, b)).norm(); };
  const double body_height = bone(kLeftKnee, kLeftHip) + bone(kLeftAnkle, kLeftKnee) +
                             bone(kSpine1, kPelvis) + bone(kSpine2, kSpine1) +
                             bone(kSpine3, kSpine2) + bone(kNeck, kSpine3) + bone(kHead, kNeck);
  r.units_m_ = params.units_m > 0 ? params.units_m
               : map.units_m > 0  ? map.units_m
                                  : guess_units(source_height, body_height);

  // Up axis: the spine of the first frame points up.
  std::vector<Eigen::Isometry3d> world;
  bvh.world_transforms(0, &world);
  const Vector3d spine =
      world[map.source[kNeck]].translation() - world[map.source[kPelvis]].translation();
  const bool z_up = params.up == UpAxis::kDetect ? std::abs(spine.z()) > std::abs(spine.y())
                                                 : params.up == UpAxis::kZ;
  if (z_up) {
    r.z_up_ = true;
    r.up_ = Eigen::AngleAxisd(-M_PI / 2, Vector3d::UnitX()).toRotationMatrix();
  }
  FUSION_RETURN_IF_ERROR(r.align(file));
  return r;
}

Result<Retargeter> Retargeter::hand(const BvhMotion& bvh, Side side,
                                    std::shared_ptr<const BodyModel> model,
                                    const RetargetParams& params, std::string_view file) {
  if (bvh.num_frames() < 1)
    return Status::error(ErrorCode::kInvalidArgument, cat(file, ": no frames"));
  Retargeter r(bvh, std::move(model));
  r.fps_ = params.fps;
  r.hand_only_ = true;
  r.side_ = side;
  // ManipNet names; SMPL-X orders the fingers index, middle, pinky, ring, thumb.
  static constexpr const char* kFingers[] = {"INDEX", "MIDDLE", "PINKY", "RING"};
  const int first = first_finger_joint(side);
  const int wrist = side == Side::kLeft ? kLeftWrist : kRightWrist;
  std::vector<std::string> missing;
  auto find = [&](const std::string& name) {
    const int j = bvh.find(name);
    if (j < 0) missing.push_back(name);
    return j;
  };
  r.drivers_[wrist].source = find("WRIST");
  for (int f = 0; f < 4; ++f) {
    const std::string n = kFingers[f];
    r.drivers_[first + 3 * f].source = find(n + "_MCP");
    r.drivers_[first + 3 * f + 1].source = find(n + "_PIP_FE");
    r.drivers_[first + 3 * f + 2].source = find(n + "_DIP_FE");
  }
  // The carpometacarpal joint comes as flexion then abduction; thumb1 takes both (the world
  // rotation of the second includes the first).
  find("THUMB_CMC_FE");
  r.drivers_[first + 12].source = find("THUMB_CMC_AA");
  r.drivers_[first + 13].source = find("THUMB_MCP_FE");
  r.drivers_[first + 14].source = find("THUMB_IP_FE");
  if (!missing.empty()) {
    std::string list;
    for (const auto& m : missing) list += (list.empty() ? "" : ", ") + m;
    return Status::error(ErrorCode::kUnsupported,
                         cat(file, ": not a ManipNet-style hand skeleton: no joint ", list));
  }
  auto length = [&](int j) {
    return bvh.joints()[static_cast<size_t>(r.drivers_[j].source)].offset.norm();
  };
  const double body_index = (rest(*r.model_, first) - rest(*r.model_, wrist)).norm();
  r.units_m_ = params.units_m > 0 ? params.units_m : guess_units(length(first), body_index);

  // Handedness: in right-handed coordinates the fingers curl towards the palm, which faces -Y
  // in the axes built here (fingers along the body's x, index towards +z, as in the T-pose).
  std::vector<Eigen::Isometry3d> world;
  const int j_wrist = r.drivers_[wrist].source;
  double curl = 0;
  for (int f = 0; f < bvh.num_frames(); ++f) {
    bvh.world_transforms(f, &world);
    const Eigen::Isometry3d inv = world[j_wrist].inverse();
    Vector3d knuckles = Vector3d::Zero();
    for (int k = 0; k < 4; ++k)
      knuckles += inv * world[r.drivers_[first + 3 * k].source].translation();
    const Vector3d along = knuckles.normalized();
    const Vector3d index = inv * world[r.drivers_[first].source].translation();
    const Vector3d pinky = inv * world[r.drivers_[first + 6].source].translation();
    Vector3d lateral = index - pinky;
    lateral = (lateral - lateral.dot(along) * along).normalized();
    const Vector3d x = side == Side::kLeft ? along : Vector3d(-along);
    const Vector3d y = lateral.cross(x);
    const Vector3d tip = inv * world[r.drivers_[first + 2].source].translation();
    curl += (tip - index).dot(y);
  }
  if (curl > 0) r.reflect_ = Eigen::Vector3d(1, 1, -1).asDiagonal();
  FUSION_RETURN_IF_ERROR(r.align(file));
  return r;
}

void Retargeter::source_world(int frame, std::vector<Eigen::Isometry3d>* out) const {
  bvh_->world_transforms(frame, out);
  for (auto& t : *out) t = to_smplx_world(t);
}

Eigen::Isometry3d Retargeter::to_smplx_world(const Eigen::Isometry3d& source) const {
  const Matrix3d to_world = up_ * reflect_;
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = to_world * source.linear() * reflect_ * up_.transpose();
  t.translation() = to_world * source.translation() * units_m_;
  return t;
}

Status Retargeter::align(std::string_view file) {
  const HingeAxes hinges = hinge_axes();
  // Whether every bone towards a driven joint lies along the body's rest bone.
  bool bind_is_tpose = !hand_only_;
  for (int j = 0; j < kNumJoints; ++j) {
    const int s = drivers_[j].source;
    if (s < 0) continue;
    // Primary direction: the bone towards the next driven joint, else the source's own bone.
    const std::optional<DirectionPair> child_bone = bone_to_driven_child(j);
    DirectionPair primary;
    if (child_bone) {
      primary = *child_bone;
    } else {
      FUSION_ASSIGN_OR_RETURN(primary, own_bone(j, file));
    }
    alignment_[s] = rest_alignment(s, primary, secondary_direction(j, primary.body, hinges));
    aligned_[s] = true;
    if (child_bone) {
      bind_is_tpose = bind_is_tpose && primary.source.normalized().dot(primary.body.normalized()) >
                                           std::cos(kTPoseTolerance);
    }
  }
  // A skeleton whose bind pose already is SMPL-X's T-pose (an SMPL-X BVH, most T-posed rigs):
  // BVH frames coincide at zero rotation, so the identity is the exact alignment.
  if (bind_is_tpose) {
    for (Matrix3d& a : alignment_) a.setIdentity();
  }
  return ok_status();
}

int Retargeter::driver(int j) const { return j >= 0 && j < kNumJoints ? drivers_[j].source : -1; }

Matrix3d Retargeter::to_world_axes() const { return up_ * reflect_; }

Vector3d Retargeter::bind_offset(int a, int b) const {
  const auto& joints = bvh_->joints();
  Vector3d v = Vector3d::Zero();
  for (int k = b; k >= 0 && k != a; k = joints[k].parent) v += joints[k].offset;
  return to_world_axes() * v;
}

Retargeter::HingeAxes Retargeter::hinge_axes() const {
  HingeAxes axes;
  if (hand_only_) return axes;
  // Per hinge: the sum of (upper bone x lower bone) in the top joint's and the middle joint's
  // frames, over at most about 400 frames.
  std::vector<std::array<Vector3d, 2>> sums(std::size(kHinges),
                                            {Vector3d::Zero(), Vector3d::Zero()});
  std::vector<Eigen::Isometry3d> w;
  const int stride = std::max(1, bvh_->num_frames() / 400);
  int count = 0;
  for (int f = 0; f < bvh_->num_frames(); f += stride, ++count) {
    source_world(f, &w);
    for (size_t h = 0; h < std::size(kHinges); ++h) {
      const int a = driver(kHinges[h].top), b = driver(kHinges[h].mid),
                c = driver(kHinges[h].bottom);
      const Vector3d upper = (w[b].translation() - w[a].translation()).normalized();
      const Vector3d lower = (w[c].translation() - w[b].translation()).normalized();
      const Vector3d n = upper.cross(lower);
      sums[h][0] += w[a].linear().transpose() * n;
      sums[h][1] += w[b].linear().transpose() * n;
    }
  }
  // Less than about 3 degrees of mean bend says nothing about the axis: the parent's is carried.
  for (size_t h = 0; h < std::size(kHinges); ++h) {
    for (int k = 0; k < 2; ++k) {
      const int j = k == 0 ? kHinges[h].top : kHinges[h].mid;
      if (sums[h][k].norm() / count > 0.05) axes[j] = sums[h][k].normalized();
    }
  }
  return axes;
}

std::optional<Retargeter::DirectionPair> Retargeter::bone_to_driven_child(int j) const {
  const int s = drivers_[j].source;
  for (int c = primary_child(j); c >= 0; c = c < kNumJoints ? primary_child(c) : -1) {
    const int sc = driver(c);
    const bool below = sc >= 0 && bvh_->is_ancestor(s, sc);
    if (below) {
      const Vector3d bone = bind_offset(s, sc);
      if (bone.norm() > kZeroBone) return DirectionPair{bone, rest(*model_, c) - rest(*model_, j)};
    }
    // Past a spread joint, or a driven child at the joint's own place (a bone of zero length,
    // as CMU's LowerBack under Hips), the next driven joint down gives the direction.
    if (c >= kNumJoints || (drivers_[c].spread_to < 0 && !below)) break;
  }
  return std::nullopt;
}

Result<Retargeter::DirectionPair> Retargeter::own_bone(int j, std::string_view file) const {
  const auto& joints = bvh_->joints();
  const int s = drivers_[j].source;
  DirectionPair bone;
  bone.source = first_child_bone(s);
  if (bone.source.norm() == 0) bone.source = to_world_axes() * joints[s].offset;
  if (bone.source.norm() == 0) {
    return Status::error(ErrorCode::kInvalidArgument,
                         cat(file, ": joint '", joints[s].name, "' has no bone to align"));
  }
  // The body's bone towards the primary child, else the joint's own bone extended, else up.
  const int c = primary_child(j), parent_j = keypoint_parents()[j];
  bone.body = Vector3d::UnitY();
  if (c >= 0) {
    bone.body = rest(*model_, c) - rest(*model_, j);
  } else if (parent_j >= 0) {
    bone.body = rest(*model_, j) - rest(*model_, parent_j);
  }
  return bone;
}

Vector3d Retargeter::first_child_bone(int s) const {
  const auto& joints = bvh_->joints();
  for (int k = s;;) {
    int child = -1;
    for (size_t i = 0; i < joints.size() && child < 0; ++i)
      if (joints[i].parent == k) child = static_cast<int>(i);
    if (child < 0) return Vector3d::Zero();
    const Vector3d bone = bind_offset(s, child);
    if (bone.norm() > kZeroBone) return bone;
    k = child;
  }
}

Retargeter::DirectionPair Retargeter::secondary_direction(int j, const Vector3d& primary_body,
                                                          const HingeAxes& hinges) const {
  const int s = drivers_[j].source;
  DirectionPair second;
  auto lateral = [&](int left, int right) {
    const int sl = driver(left), sr = driver(right);
    if (sl < 0 || sr < 0) return;
    second.source = bind_offset(s, sl) - bind_offset(s, sr);
    second.body = rest(*model_, left) - rest(*model_, right);
  };
  if (j == kPelvis) lateral(kLeftHip, kRightHip);
  if (j == kSpine3) lateral(kLeftCollar, kRightCollar);
  if (j == kLeftWrist) lateral(kLeftIndex1, kLeftPinky1);
  if (j == kRightWrist) lateral(kRightIndex1, kRightPinky1);
  if (hinges[j]) {
    // In the T-pose legs bend towards -z and arms towards +z, across the bone.
    const bool leg = j == kLeftHip || j == kRightHip || j == kLeftKnee || j == kRightKnee;
    second.source = *hinges[j];
    second.body = primary_body.normalized().cross(Vector3d(0, 0, leg ? -1 : 1));
  }
  return second;
}

Matrix3d Retargeter::rest_alignment(int s, const DirectionPair& primary,
                                    const DirectionPair& secondary) const {
  const Vector3d &u = primary.source, &v = secondary.source;
  if (v.norm() > 1e-9 && std::abs(v.normalized().dot(u.normalized())) < 0.95)
    return two_vector_alignment(u, v, primary.body, secondary.body);
  // Carry the nearest aligned source ancestor's alignment down, then swing onto the bone.
  const Matrix3d inherited = inherited_alignment(s);
  return swing(inherited * u, primary.body) * inherited;
}

Matrix3d Retargeter::inherited_alignment(int s) const {
  const auto& joints = bvh_->joints();
  for (int p = joints[s].parent; p >= 0; p = joints[p].parent)
    if (aligned_[p]) return alignment_[p];
  return Matrix3d::Identity();
}

void Retargeter::world_rotations(const std::vector<Eigen::Isometry3d>& source,
                                 std::array<Matrix3d, kNumJoints>* out) const {
  auto& g = *out;
  const auto& parents = keypoint_parents();
  for (int j = 0; j < kNumJoints; ++j) {
    const Driver& dr = drivers_[j];
    if (dr.source >= 0) {
      g[j] = source[dr.source].linear() * alignment_[dr.source].transpose();
    } else {
      g[j] = parents[j] >= 0 ? g[parents[j]] : Matrix3d::Identity();
    }
  }
  // Spread joints, in order: a share of the rotation from their (already spread) parent to the
  // joint they spread towards.
  for (int j = 0; j < kNumJoints; ++j) {
    const Driver& dr = drivers_[j];
    if (dr.spread_to < 0) continue;
    const Matrix3d& base = g[parents[j]];
    const Eigen::Quaterniond q(Matrix3d(base.transpose() * g[dr.spread_to]));
    g[j] = base * Eigen::Quaterniond::Identity().slerp(dr.fraction, q).toRotationMatrix();
  }
}

body::Pose Retargeter::pose(int frame) const {
  std::vector<Eigen::Isometry3d> w;
  source_world(frame, &w);
  std::array<Matrix3d, kNumJoints> g;
  world_rotations(w, &g);
  const auto& parents = keypoint_parents();
  body::Pose pose = body::Pose::rest();
  for (int j = 0; j < kNumJoints; ++j) {
    const Matrix3d l = parents[j] < 0 ? g[j] : Matrix3d(g[parents[j]].transpose() * g[j]);
    pose.axis_angle[j] = matrix_to_axis_angle<double>(l).cast<float>();
  }
  if (!hand_only_) {
    const Vector3d pelvis = w[drivers_[kPelvis].source].translation();
    pose.translation = (pelvis - rest(*model_, kPelvis)).cast<float>();
  }
  return pose;
}

Sequence Retargeter::sequence(std::string name, std::string source) const {
  Sequence seq;
  seq.name = std::move(name);
  seq.source = std::move(source);
  seq.fps = 1.0 / bvh_->frame_time_s();
  for (int f = 0; f < bvh_->num_frames(); ++f) seq.frames.push_back(pose(f));
  seq.has_hands = drivers_[kLeftIndex1].source >= 0 && drivers_[kRightIndex1].source >= 0;
  return fps_ > 0 ? resampled(seq, fps_) : seq;
}

HandClip Retargeter::hand_clip(std::string name, std::string source) const {
  HandClip clip;
  clip.name = std::move(name);
  clip.source = std::move(source);
  clip.fps = 1.0 / bvh_->frame_time_s();
  clip.side = side_;
  const int first = first_finger_joint(side_);
  for (int f = 0; f < bvh_->num_frames(); ++f) {
    const body::Pose p = pose(f);
    HandClip::Fingers fingers;
    for (int k = 0; k < kNumHandJoints; ++k) fingers[k] = p.axis_angle[first + k];
    clip.frames.push_back(fingers);
  }
  return fps_ > 0 ? resampled(clip, fps_) : clip;
}

RetargetFidelity Retargeter::fidelity() const {
  struct GroupDef {
    const char* name;
    std::vector<int> joints;
  };
  const std::vector<GroupDef> defs = {{"legs",
                                       {kLeftHip, kRightHip, kLeftKnee, kRightKnee, kLeftAnkle,
                                        kRightAnkle, kLeftFoot, kRightFoot}},
                                      {"spine and head", {kSpine1, kSpine2, kSpine3, kNeck, kHead}},
                                      {"arms",
                                       {kLeftCollar, kRightCollar, kLeftShoulder, kRightShoulder,
                                        kLeftElbow, kRightElbow, kLeftWrist, kRightWrist}},
                                      {"fingers", [] {
                                         std::vector<int> f;
                                         for (int j = kLeftIndex1; j < kNumJoints; ++j)
                                           f.push_back(j);
                                         return f;
                                       }()}};
  RetargetFidelity out;
  std::vector<Eigen::Isometry3d> w;
  FkFrame fk;
  // Hand retargets compare relative to the wrist: its world position is not retargeted.
  const int wrist = side_ == Side::kLeft ? kLeftWrist : kRightWrist;
  std::vector<double> sum(defs.size(), 0), max(defs.size(), 0);
  std::vector<int> joints(defs.size(), 0);
  double total = 0;
  long count = 0;
  for (int f = 0; f < bvh_->num_frames(); ++f) {
    source_world(f, &w);
    const body::Pose p = pose(f);
    forward_kinematics(*model_, p, &fk);
    for (size_t g = 0; g < defs.size(); ++g) {
      int n = 0;
      for (int j : defs[g].joints) {
        const int s = drivers_[j].source;
        if (s < 0 || (hand_only_ && j == wrist)) continue;
        Vector3d src = w[s].translation(), got = fk.positions[j].cast<double>();
        if (hand_only_) {
          src -= w[drivers_[wrist].source].translation();
          got -= fk.positions[wrist].cast<double>();
        }
        const double e = (src - got).norm();
        sum[g] += e;
        max[g] = std::max(max[g], e);
        total += e;
        ++count;
        ++n;
      }
      joints[g] = n;
    }
  }
  for (size_t g = 0; g < defs.size(); ++g) {
    if (joints[g] == 0) continue;
    out.groups.push_back(
        {defs[g].name, joints[g], sum[g] / (joints[g] * bvh_->num_frames()), max[g]});
  }
  out.mean_m = count > 0 ? total / count : 0;
  return out;
}

}  // namespace fusion::data
