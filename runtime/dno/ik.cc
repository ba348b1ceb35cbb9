#include "dno/ik.h"

#include <Eigen/Cholesky>

#include "core/rotation.h"

namespace fusion::dno {
namespace {

using namespace body;
using Eigen::MatrixXd;
using Eigen::Vector3f;
using Eigen::VectorXd;

// The joints IK moves: the global orientation and everything above the hips.
std::vector<int> free_joints() {
  std::vector<int> j = {kPelvis,    kSpine1,     kSpine2,      kSpine3,       kNeck,
                        kHead,      kLeftCollar, kRightCollar, kLeftShoulder, kRightShoulder,
                        kLeftElbow, kRightElbow, kLeftWrist,   kRightWrist};
  for (int k = kLeftIndex1; k < kNumJoints; ++k) j.push_back(k);
  return j;
}

VectorXd residual(const BodyModel& model, const Pose& pose, const IkObservation& o,
                  const IkFrameTargets& t, double orientation_weight, FkFrame* fk) {
  forward_kinematics(model, pose, fk);
  VectorXd r(3 * o.positions.size() + 9 * o.orientations.size());
  int row = 0;
  for (size_t i = 0; i < o.positions.size(); ++i) {
    const Vector3f d = fk->positions[o.positions[i]] - t.positions[i];
    for (int k = 0; k < 3; ++k) r[row++] = d[k];
  }
  for (size_t i = 0; i < o.orientations.size(); ++i) {
    const Eigen::Matrix3f d = fk->rotations[o.orientations[i]] - t.rotations[i];
    for (int k = 0; k < 9; ++k) r[row++] = orientation_weight * d(k / 3, k % 3);
  }
  return r;
}

}  // namespace

std::vector<Pose> solve_ik(const BodyModel& model, const IkObservation& observed,
                           const std::vector<IkFrameTargets>& frames, const IkParams& params) {
  const std::vector<int> joints = free_joints();
  const int n = 3 * static_cast<int>(joints.size());
  std::vector<Pose> out;
  Pose pose = Pose::rest();
  FkFrame fk;
  const float pelvis_height = model.pelvis_height_m();
  int anchor = -1;  // the observed position the root goes under
  for (size_t i = 0; i < observed.positions.size(); ++i)
    if (observed.positions[i] == kHead || anchor < 0) anchor = static_cast<int>(i);
  for (const IkFrameTargets& t : frames) {
    if (anchor >= 0) {
      const Vector3f& a = t.positions[static_cast<size_t>(anchor)];
      pose.translation = Vector3f(a.x(), pelvis_height, a.z()) - model.rest_positions()[kPelvis];
    }
    for (int it = 0; it < params.iterations; ++it) {
      const VectorXd r = residual(model, pose, observed, t, params.orientation_weight, &fk);
      if (r.size() == 0) break;
      MatrixXd jacobian(r.size(), n);
      constexpr float kStep = 1e-4f;
      for (size_t j = 0; j < joints.size(); ++j) {
        for (int k = 0; k < 3; ++k) {
          Pose moved = pose;
          moved.axis_angle[joints[j]][k] += kStep;
          jacobian.col(static_cast<int>(3 * j) + k) =
              (residual(model, moved, observed, t, params.orientation_weight, &fk) - r) / kStep;
        }
      }
      const MatrixXd jtj =
          jacobian.transpose() * jacobian + params.damping * MatrixXd::Identity(n, n);
      const VectorXd step = jtj.ldlt().solve(-jacobian.transpose() * r);
      for (size_t j = 0; j < joints.size(); ++j)
        for (int k = 0; k < 3; ++k)
          pose.axis_angle[joints[j]][k] += static_cast<float>(step[static_cast<int>(3 * j) + k]);
    }
    out.push_back(pose);
  }
  return out;
}

}  // namespace fusion::dno
