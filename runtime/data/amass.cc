#include "data/amass.h"

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>

#include "core/npz.h"
#include "core/rotation.h"
#include "core/strings.h"

namespace fusion::data {
namespace {

using Eigen::Matrix3f;
using Eigen::Vector3f;

// Z up to Y up: -90 degrees about X, (x, y, z) -> (x, z, -y).
Matrix3f z_up_to_y_up() {
  return Eigen::AngleAxisf(static_cast<float>(-M_PI / 2), Vector3f::UnitX()).toRotationMatrix();
}

// SMPL+H (52 joints) to SMPL-X (55): body 0..21 the same, then jaw and eyes missing.
int smplh_to_smplx(int j) { return j < 22 ? j : j + 3; }

}  // namespace

Result<Sequence> read_amass(const std::string& path, const AmassOptions& options) {
  FUSION_ASSIGN_OR_RETURN(const NpzArchive npz, NpzArchive::read(path));
  FUSION_ASSIGN_OR_RETURN(const NpyArray* poses_array, npz.get("poses"));
  if (poses_array->shape.size() != 2 ||
      (poses_array->shape[1] != 165 && poses_array->shape[1] != 156)) {
    return Status::error(ErrorCode::kInvalidArgument,
                         cat(path, ": array 'poses' has shape ", poses_array->shape_string(),
                             ", expected (N, 165) SMPL-X or (N, 156) SMPL+H axis-angle"));
  }
  const int64_t n = poses_array->shape[0];
  const int64_t width = poses_array->shape[1];
  const int64_t trans_shape[] = {n, 3};
  FUSION_ASSIGN_OR_RETURN(const NpyArray* trans_array,
                          npz.get("trans", trans_shape, "(N, 3) with N the frames of 'poses'"));
  const NpyArray* rate = nullptr;
  for (const char* name : {"mocap_frame_rate", "mocap_framerate"})
    if (npz.contains(name)) rate = *npz.get(name);
  if (rate == nullptr) {
    return Status::error(ErrorCode::kNotFound,
                         cat(path, ": no 'mocap_frame_rate' (or 'mocap_framerate')"));
  }
  FUSION_ASSIGN_OR_RETURN(const std::vector<double> rate_values, rate->to_double());
  if (rate_values.size() != 1 || !(rate_values[0] > 0) || !std::isfinite(rate_values[0])) {
    return Status::error(ErrorCode::kInvalidArgument,
                         cat(path, ": 'mocap_frame_rate' must be one positive number"));
  }
  FUSION_ASSIGN_OR_RETURN(const std::vector<float> poses, poses_array->to_float());
  FUSION_ASSIGN_OR_RETURN(const std::vector<float> trans, trans_array->to_float());
  for (float v : poses)
    if (!std::isfinite(v))
      return Status::error(ErrorCode::kInvalidArgument, cat(path, ": 'poses' is not finite"));
  for (float v : trans)
    if (!std::isfinite(v))
      return Status::error(ErrorCode::kInvalidArgument, cat(path, ": 'trans' is not finite"));

  Sequence seq;
  seq.name = std::filesystem::path(path).stem().string();
  seq.source = path;
  seq.fps = rate_values[0];
  if (npz.contains("betas")) {
    FUSION_ASSIGN_OR_RETURN(const NpyArray* betas, npz.get("betas"));
    FUSION_ASSIGN_OR_RETURN(seq.betas, betas->to_float());
  }
  const Matrix3f up = z_up_to_y_up();
  const Vector3f& p0 = options.pelvis_rest_m;
  const int joints = static_cast<int>(width / 3);
  seq.frames.resize(static_cast<size_t>(n), body::Pose::rest());
  for (int64_t f = 0; f < n; ++f) {
    body::Pose& pose = seq.frames[static_cast<size_t>(f)];
    for (int j = 0; j < joints; ++j) {
      const float* v = &poses[static_cast<size_t>(f * width + 3 * j)];
      pose.axis_angle[width == 165 ? j : smplh_to_smplx(j)] = Vector3f(v[0], v[1], v[2]);
    }
    // The body turns about the pelvis: the global orientation and the pelvis's path both turn.
    pose.axis_angle[0] =
        matrix_to_axis_angle<float>(Matrix3f(up * axis_angle_to_matrix<float>(pose.axis_angle[0])));
    const Vector3f t(trans[f * 3], trans[f * 3 + 1], trans[f * 3 + 2]);
    pose.translation = up * (t + p0) - p0;
  }
  // Hands count as captured when any finger moves off the rest pose.
  for (const auto& pose : seq.frames)
    for (int j = body::kLeftIndex1; j < body::kNumJoints; ++j)
      if (pose.axis_angle[j].norm() > 1e-4f) seq.has_hands = true;
  if (options.fps > 0) seq = resampled(seq, options.fps);
  return seq;
}

Status write_amass(const Sequence& sequence, const std::string& path, const AmassOptions& options) {
  const int64_t n = sequence.num_frames();
  const Matrix3f down = z_up_to_y_up().transpose();
  const Vector3f& p0 = options.pelvis_rest_m;
  std::vector<float> poses(static_cast<size_t>(n * 165));
  std::vector<float> trans(static_cast<size_t>(n * 3));
  for (int64_t f = 0; f < n; ++f) {
    const body::Pose& pose = sequence.frames[static_cast<size_t>(f)];
    for (int j = 0; j < body::kNumJoints; ++j) {
      Vector3f aa = pose.axis_angle[j];
      if (j == 0)
        aa = matrix_to_axis_angle<float>(Matrix3f(down * axis_angle_to_matrix<float>(aa)));
      for (int k = 0; k < 3; ++k) poses[static_cast<size_t>(f * 165 + 3 * j + k)] = aa[k];
    }
    const Vector3f t = down * (pose.translation + p0) - p0;
    for (int k = 0; k < 3; ++k) trans[static_cast<size_t>(f * 3 + k)] = t[k];
  }
  std::vector<float> betas = sequence.betas;
  if (betas.empty()) betas.assign(16, 0.0f);
  NpzArchive npz;
  npz.set("poses", NpyArray::from_float({n, 165}, poses));
  npz.set("trans", NpyArray::from_float({n, 3}, trans));
  npz.set("betas", NpyArray::from_float({static_cast<int64_t>(betas.size())}, betas));
  const double rate = sequence.fps;
  npz.set("mocap_frame_rate", NpyArray::from_double({}, std::span<const double>(&rate, 1)));
  npz.set("gender", NpyArray::from_string("neutral"));
  npz.set("surface_model_type", NpyArray::from_string("smplx"));
  return npz.write(path);
}

}  // namespace fusion::data
