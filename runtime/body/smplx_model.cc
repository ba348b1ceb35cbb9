#include "body/smplx_model.h"

#include <ATen/ATen.h>

#include "body/kinematics_torch.h"
#include "core/npz.h"
#include "core/strings.h"

namespace fusion::body {
namespace {

// The array as a float tensor after checking its shape; errors name file and array.
Result<at::Tensor> float_array(const NpzArchive& npz, std::string_view name,
                               std::vector<int64_t> shape, std::string_view expected) {
  FUSION_ASSIGN_OR_RETURN(const NpyArray* array, npz.get(name, shape, expected));
  FUSION_ASSIGN_OR_RETURN(std::vector<float> values, array->to_float());
  auto t = at::from_blob(values.data(), array->shape, at::kFloat).clone();
  if (!at::isfinite(t).all().item<bool>()) {
    return Status::error(ErrorCode::kInvalidArgument, cat("'", npz.path(), "': array '", name,
                                                          "' holds NaN or infinite values"));
  }
  return t;
}

}  // namespace

Result<SmplxModel> SmplxModel::load(const std::string& path) {
  FUSION_ASSIGN_OR_RETURN(const NpzArchive npz, NpzArchive::read(path));
  SmplxModel m;
  m.path = path;

  FUSION_ASSIGN_OR_RETURN(m.v_template, float_array(npz, "v_template", {-1, 3}, "(V, 3)"));
  const int64_t v = m.v_template.size(0);
  const std::string with_v = cat(" with V = ", v);
  if (v < 1) {
    return Status::error(ErrorCode::kInvalidArgument,
                         cat("'", path, "': array 'v_template' is empty"));
  }
  FUSION_ASSIGN_OR_RETURN(m.shapedirs,
                          float_array(npz, "shapedirs", {v, 3, -1}, cat("(V, 3, S)", with_v)));
  FUSION_ASSIGN_OR_RETURN(m.posedirs, float_array(npz, "posedirs", {v, 3, (kNumJoints - 1) * 9},
                                                  cat("(V, 3, 486)", with_v)));
  FUSION_ASSIGN_OR_RETURN(m.j_regressor,
                          float_array(npz, "J_regressor", {kNumJoints, v}, cat("(55, V)", with_v)));
  FUSION_ASSIGN_OR_RETURN(m.weights,
                          float_array(npz, "weights", {v, kNumJoints}, cat("(V, 55)", with_v)));

  // Kinematic tree: row 0 holds the parents (the root's is -1 or 2^32 - 1).
  const std::vector<int64_t> kintree_shape = {2, kNumJoints};
  FUSION_ASSIGN_OR_RETURN(const NpyArray* kintree,
                          npz.get("kintree_table", kintree_shape, "(2, 55)"));
  FUSION_ASSIGN_OR_RETURN(const std::vector<int64_t> tree, kintree->to_int64());
  const auto& parents = keypoint_parents();
  for (int j = 1; j < kNumJoints; ++j) {
    if (tree[static_cast<size_t>(j)] != parents[j]) {
      return Status::error(ErrorCode::kInvalidArgument,
                           cat("'", path, "': array 'kintree_table' gives joint ", j, " parent ",
                               tree[static_cast<size_t>(j)], ", SMPL-X's tree has ", parents[j]));
    }
  }

  const std::vector<int64_t> faces_shape = {-1, 3};
  FUSION_ASSIGN_OR_RETURN(const NpyArray* faces, npz.get("f", faces_shape, "(F, 3)"));
  FUSION_ASSIGN_OR_RETURN(std::vector<int64_t> face_ids, faces->to_int64());
  for (const int64_t id : face_ids) {
    if (id < 0 || id >= v) {
      return Status::error(ErrorCode::kOutOfRange,
                           cat("'", path, "': array 'f' names vertex ", id, " of ", v));
    }
  }
  m.faces = at::tensor(face_ids, at::kLong).view({-1, 3});

  const auto weight_sums = m.weights.sum(1);
  if ((weight_sums - 1).abs().max().item<float>() > 1e-3f) {
    return Status::error(ErrorCode::kInvalidArgument,
                         cat("'", path, "': array 'weights' has rows that do not sum to 1"));
  }
  return m;
}

at::Tensor shaped_vertices(const SmplxModel& model, const at::Tensor& betas) {
  const int64_t b = betas.size(0);
  FUSION_CHECK(b <= model.num_shape_dirs(), "more betas than shape dirs");
  return model.v_template + at::matmul(model.shapedirs.narrow(2, 0, b), betas);
}

SkinnedMesh skin(const SmplxModel& model, const at::Tensor& betas,
                 const at::Tensor& local_rotations, const at::Tensor& translation) {
  const auto opts = local_rotations.options();
  const auto v_shaped = shaped_vertices(model, betas).to(opts);          // (V, 3)
  const auto joints = at::matmul(model.j_regressor.to(opts), v_shaped);  // (55, 3)

  // Forward kinematics with this shape's joints (fingertips unused here).
  std::array<Eigen::Vector3f, kNumKeypoints> rest{};
  auto joints_cpu = joints.detach().to(at::kFloat).contiguous();
  auto a = joints_cpu.accessor<float, 2>();
  for (int j = 0; j < kNumJoints; ++j) rest[j] = Eigen::Vector3f(a[j][0], a[j][1], a[j][2]);
  for (int k = kNumJoints; k < kNumKeypoints; ++k) rest[k] = rest[keypoint_parents()[k]];
  const TorchBody torch_body(BodyModel(rest), local_rotations.scalar_type());
  const FkTensors fk = forward_kinematics(torch_body, local_rotations, translation);
  const auto g_rot = fk.rotations.narrow(-3, 0, kNumJoints);  // (..., 55, 3, 3)
  const auto g_pos = fk.positions.narrow(-2, 0, kNumJoints);  // (..., 55, 3)

  // Pose blend shapes over (R_j - I) of joints 1..54.
  const auto eye = at::eye(3, opts);
  const auto pose_feature = (local_rotations.narrow(-3, 1, kNumJoints - 1) - eye).flatten(-3);
  const auto v_posed =
      v_shaped + at::matmul(model.posedirs.to(opts), pose_feature.unsqueeze(-1).unsqueeze(-3))
                     .squeeze(-1);  // (..., V, 3)

  // Skinning transforms: x -> G_R (x - J) + G_t, blended by the weights.
  const auto t = g_pos - at::matmul(g_rot, joints.unsqueeze(-1)).squeeze(-1);  // (..., 55, 3)
  const auto w = model.weights.to(opts);                                       // (V, 55)
  const auto blended_rot =
      at::matmul(w, g_rot.flatten(-2)).unflatten(-1, {3, 3});  // (..., V, 3, 3)
  const auto blended_t = at::matmul(w, t);                     // (..., V, 3)
  const auto vertices = at::matmul(blended_rot, v_posed.unsqueeze(-1)).squeeze(-1) + blended_t;
  return {vertices, g_pos};
}

}  // namespace fusion::body
