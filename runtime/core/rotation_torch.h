// Rotation maths on LibTorch tensors: batched over any leading dimensions, float32 or float64,
// and differentiable (gradients are finite at the identity and at small angles).
//
// Same conventions as core/rotation.h: column vectors, axis-angle (..., 3), quaternions
// (..., 4) as (x, y, z, w), matrices (..., 3, 3), 6D (..., 6) = the first two columns, heading =
// yaw about +Y. All functions are pure and thread-safe.
#pragma once

#include <ATen/core/Tensor.h>

namespace fusion {

// (..., 3) -> (..., 3, 3)
at::Tensor axis_angle_to_matrix(const at::Tensor& axis_angle);
// (..., 3, 3) -> (..., 3); angles in [0, pi]
at::Tensor matrix_to_axis_angle(const at::Tensor& rotation);
// (..., 3, 3) -> (..., 4) with w >= 0
at::Tensor matrix_to_quaternion(const at::Tensor& rotation);
// (..., 4), not necessarily unit -> (..., 3, 3)
at::Tensor quaternion_to_matrix(const at::Tensor& xyzw);
// (..., 3) -> (..., 4)
at::Tensor axis_angle_to_quaternion(const at::Tensor& axis_angle);
// (..., 4) -> (..., 3)
at::Tensor quaternion_to_axis_angle(const at::Tensor& xyzw);
// (..., 3, 3) -> (..., 6)
at::Tensor matrix_to_rotation_6d(const at::Tensor& rotation);
// (..., 6) -> (..., 3, 3), Gram-Schmidt
at::Tensor rotation_6d_to_matrix(const at::Tensor& d6);
// (..., 3, 3) -> (...): yaw about +Y of the forward (+Z) axis, radians
at::Tensor heading_angle(const at::Tensor& rotation);
// (...) -> (..., 3, 3): rotation about +Y
at::Tensor yaw_matrix(const at::Tensor& yaw);

}  // namespace fusion
