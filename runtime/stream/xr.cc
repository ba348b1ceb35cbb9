#include "stream/xr.h"

#include "body/skeleton.h"

namespace fusion::stream {
namespace {

using Eigen::Matrix3f;

// The XR frame's axes, in world coordinates, when the SMPL-X body is at rest.
Matrix3f axes(const Eigen::Vector3f& x, const Eigen::Vector3f& y, const Eigen::Vector3f& z) {
  Matrix3f m;
  m.col(0) = x;
  m.col(1) = y;
  m.col(2) = z;
  return m;
}

const Matrix3f& head_rest() {  // looking along +Z: -Z_xr = +Z
  static const Matrix3f m =
      axes(-Eigen::Vector3f::UnitX(), Eigen::Vector3f::UnitY(), -Eigen::Vector3f::UnitZ());
  return m;
}

const Matrix3f& hand_rest(bool left) {  // bones along +X (left) or -X (right), backs up
  static const Matrix3f l =
      axes(Eigen::Vector3f::UnitZ(), Eigen::Vector3f::UnitY(), -Eigen::Vector3f::UnitX());
  static const Matrix3f r =
      axes(-Eigen::Vector3f::UnitZ(), Eigen::Vector3f::UnitY(), Eigen::Vector3f::UnitX());
  return left ? l : r;
}

}  // namespace

Matrix3f head_from_xr(const Eigen::Quaternionf& view) {
  return view.normalized().toRotationMatrix() * head_rest().transpose();
}
Eigen::Quaternionf head_to_xr(const Matrix3f& head) {
  return Eigen::Quaternionf(Matrix3f(head * head_rest())).normalized();
}
Matrix3f hand_from_xr(const Eigen::Quaternionf& joint, bool left) {
  return joint.normalized().toRotationMatrix() * hand_rest(left).transpose();
}
Eigen::Quaternionf hand_to_xr(const Matrix3f& joint, bool left) {
  return Eigen::Quaternionf(Matrix3f(joint * hand_rest(left))).normalized();
}

Eigen::Vector3f eye_offset(const body::BodyModel& body) {
  const auto& rest = body.rest_positions();
  return 0.5f * (rest[body::kLeftEye] + rest[body::kRightEye]) - rest[body::kHead];
}

const std::array<int, kNumXrHandJoints>& xr_hand_keypoints(bool left) {
  using namespace body;
  // palm, wrist, thumb metacarpal/proximal/distal/tip, then index, middle, ring, little as
  // metacarpal/proximal/intermediate/distal/tip.
  static const std::array<int, kNumXrHandJoints> l = {-1,
                                                      kLeftWrist,
                                                      kLeftThumb1,
                                                      kLeftThumb2,
                                                      kLeftThumb3,
                                                      kLeftThumbTip,
                                                      -1,
                                                      kLeftIndex1,
                                                      kLeftIndex2,
                                                      kLeftIndex3,
                                                      kLeftIndexTip,
                                                      -1,
                                                      kLeftMiddle1,
                                                      kLeftMiddle2,
                                                      kLeftMiddle3,
                                                      kLeftMiddleTip,
                                                      -1,
                                                      kLeftRing1,
                                                      kLeftRing2,
                                                      kLeftRing3,
                                                      kLeftRingTip,
                                                      -1,
                                                      kLeftPinky1,
                                                      kLeftPinky2,
                                                      kLeftPinky3,
                                                      kLeftPinkyTip};
  static const std::array<int, kNumXrHandJoints> r = [] {
    std::array<int, kNumXrHandJoints> m{};
    for (int i = 0; i < kNumXrHandJoints; ++i) m[i] = l[i] < 0 ? -1 : mirrored_keypoints()[l[i]];
    return m;
  }();
  return left ? l : r;
}

}  // namespace fusion::stream
