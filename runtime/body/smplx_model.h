// A user's SMPL-X model file (SMPLX_NEUTRAL.npz and friends: a zip of .npy arrays, stored or
// deflated), and linear blend skinning with it.
//
// The file is licensed by its owners and never shipped; users give its path. SmplxModel is
// immutable after load() and may be shared between threads.
#pragma once

#include <ATen/core/Tensor.h>

#include <array>
#include <string>

#include "body/skeleton.h"
#include "core/status.h"

namespace fusion::body {

struct SmplxModel {
  std::string path;
  at::Tensor v_template;   // (V, 3) float, model frame (Y up, facing +Z), metres
  at::Tensor shapedirs;    // (V, 3, S) float: shape (and, past 300, expression) blend shapes
  at::Tensor posedirs;     // (V, 3, 486) float: pose blend shapes over (R_j - I), j = 1..54
  at::Tensor j_regressor;  // (55, V) float: rest joints = j_regressor * shaped vertices
  at::Tensor weights;      // (V, 55) float: skinning weights, rows sum to 1
  at::Tensor faces;        // (F, 3) int64 vertex ids

  int64_t num_vertices() const { return v_template.size(0); }
  int64_t num_shape_dirs() const { return shapedirs.size(2); }

  // Loads and checks every array: names, ranks, sizes against each other, the kinematic tree
  // against SMPL-X's, finite values, face ids in range. On any error nothing is returned and the
  // message names the file and the array.
  static Result<SmplxModel> load(const std::string& path);
};

// Shaped rest vertices: v_template + shapedirs[:, :, :B] * betas. betas (B,) float, B <= S.
at::Tensor shaped_vertices(const SmplxModel& model, const at::Tensor& betas);

struct SkinnedMesh {
  at::Tensor vertices;  // (..., V, 3) world, metres
  at::Tensor joints;    // (..., 55, 3) world, metres: the skeleton's joints after FK
};

// Linear blend skinning with pose blend shapes, batched over leading dimensions and
// differentiable in the pose (not in betas). betas (B,); local_rotations (..., 55, 3, 3);
// translation (..., 3).
SkinnedMesh skin(const SmplxModel& model, const at::Tensor& betas,
                 const at::Tensor& local_rotations, const at::Tensor& translation);

// The SMPL-X mesh's usual fingertip vertices, in Fingertip order (thumb, index, middle, ring,
// pinky; left then right).
inline constexpr std::array<int, kNumFingertips> kSmplxFingertipVertices = {
    5361, 4933, 5058, 5169, 5286, 8079, 7669, 7794, 7905, 8022};

}  // namespace fusion::body
