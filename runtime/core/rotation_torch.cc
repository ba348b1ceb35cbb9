#include "core/rotation_torch.h"

#include <ATen/ATen.h>

namespace fusion {
namespace {

// Below this squared angle the closed forms are replaced by their Taylor series.
double small_angle2(const at::Tensor& t) { return t.scalar_type() == at::kDouble ? 1e-12 : 1e-6; }

// (..., 3) -> (..., 3, 3) cross-product matrix.
at::Tensor skew(const at::Tensor& v) {
  const auto x = v.select(-1, 0), y = v.select(-1, 1), z = v.select(-1, 2);
  const auto o = at::zeros_like(x);
  return at::stack({o, -z, y, z, o, -x, -y, x, o}, -1).unflatten(-1, {3, 3});
}

// sqrt(max(x, 0)) with a zero (not NaN) gradient where x <= 0.
at::Tensor sqrt_positive(const at::Tensor& x) {
  const auto positive = x > 0;
  return at::where(positive, at::sqrt(at::where(positive, x, at::ones_like(x))), at::zeros_like(x));
}

at::Tensor normalize(const at::Tensor& v) { return v / v.norm(2, -1, true).clamp_min(1e-12); }

}  // namespace

at::Tensor axis_angle_to_matrix(const at::Tensor& axis_angle) {
  const auto theta2 = (axis_angle * axis_angle).sum(-1, true).unsqueeze(-1);  // (..., 1, 1)
  const auto small = theta2 < small_angle2(axis_angle);
  const auto safe2 = at::where(small, at::ones_like(theta2), theta2);
  const auto theta = at::sqrt(safe2);
  // R = I + a K + b K^2, with a = sin(t)/t and b = (1 - cos(t))/t^2.
  const auto a = at::where(small, 1 - theta2 / 6, at::sin(theta) / theta);
  const auto b = at::where(small, 0.5 - theta2 / 24, (1 - at::cos(theta)) / safe2);
  const auto k = skew(axis_angle);
  const auto eye = at::eye(3, axis_angle.options()).expand_as(k);
  return eye + a * k + b * at::matmul(k, k);
}

at::Tensor matrix_to_quaternion(const at::Tensor& rotation) {
  const auto m = rotation.flatten(-2);  // (..., 9)
  const auto m00 = m.select(-1, 0), m01 = m.select(-1, 1), m02 = m.select(-1, 2);
  const auto m10 = m.select(-1, 3), m11 = m.select(-1, 4), m12 = m.select(-1, 5);
  const auto m20 = m.select(-1, 6), m21 = m.select(-1, 7), m22 = m.select(-1, 8);
  // 2|q_i| for i in (w, x, y, z); every candidate is exact, the largest is best conditioned.
  const auto q_abs = sqrt_positive(at::stack(
      {1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22}, -1));
  const auto sq = q_abs * q_abs;
  const auto candidates =
      at::stack({at::stack({sq.select(-1, 0), m21 - m12, m02 - m20, m10 - m01}, -1),
                 at::stack({m21 - m12, sq.select(-1, 1), m10 + m01, m02 + m20}, -1),
                 at::stack({m02 - m20, m10 + m01, sq.select(-1, 2), m12 + m21}, -1),
                 at::stack({m10 - m01, m20 + m02, m21 + m12, sq.select(-1, 3)}, -1)},
                -2);  // (..., 4, 4) rows: candidate from (w, x, y, z)
  const auto scaled = candidates / (2 * q_abs.unsqueeze(-1).clamp_min(0.1));
  // Pick, per rotation, the candidate row with the largest |q_i|.
  auto index_shape = scaled.sizes().vec();
  index_shape[index_shape.size() - 2] = 1;
  const auto best = q_abs.argmax(-1, true).unsqueeze(-1).expand(index_shape);  // (..., 1, 4)
  const auto wxyz = scaled.gather(-2, best).squeeze(-2);
  auto xyzw = at::cat({wxyz.narrow(-1, 1, 3), wxyz.narrow(-1, 0, 1)}, -1);
  // One hemisphere: w >= 0.
  return at::where(xyzw.narrow(-1, 3, 1) < 0, -xyzw, xyzw);
}

at::Tensor quaternion_to_matrix(const at::Tensor& xyzw) {
  const auto x = xyzw.select(-1, 0), y = xyzw.select(-1, 1), z = xyzw.select(-1, 2),
             w = xyzw.select(-1, 3);
  const auto two_s = 2.0 / (xyzw * xyzw).sum(-1);
  return at::stack({1 - two_s * (y * y + z * z), two_s * (x * y - z * w), two_s * (x * z + y * w),
                    two_s * (x * y + z * w), 1 - two_s * (x * x + z * z), two_s * (y * z - x * w),
                    two_s * (x * z - y * w), two_s * (y * z + x * w), 1 - two_s * (x * x + y * y)},
                   -1)
      .unflatten(-1, {3, 3});
}

at::Tensor axis_angle_to_quaternion(const at::Tensor& axis_angle) {
  const auto theta2 = (axis_angle * axis_angle).sum(-1, true);
  const auto small = theta2 < small_angle2(axis_angle);
  const auto theta = at::sqrt(at::where(small, at::ones_like(theta2), theta2));
  // sin(t/2)/t, with its series near zero.
  const auto k = at::where(small, 0.5 - theta2 / 48, at::sin(theta / 2) / theta);
  const auto w = at::where(small, 1 - theta2 / 8, at::cos(theta / 2));
  return at::cat({axis_angle * k, w}, -1);
}

at::Tensor quaternion_to_axis_angle(const at::Tensor& xyzw) {
  const auto q = at::where(xyzw.narrow(-1, 3, 1) < 0, -xyzw, xyzw);
  const auto xyz = q.narrow(-1, 0, 3);
  const auto w = q.narrow(-1, 3, 1);
  const auto s2 = (xyz * xyz).sum(-1, true);
  const auto small = s2 < small_angle2(xyzw);
  const auto s = at::sqrt(at::where(small, at::ones_like(s2), s2));
  const auto angle = 2 * at::atan2(s, w);
  // Near the identity: angle / sin(angle / 2) ~ 2 / w.
  const auto factor = at::where(small, 2 / w, angle / s);
  return xyz * factor;
}

at::Tensor matrix_to_axis_angle(const at::Tensor& rotation) {
  return quaternion_to_axis_angle(matrix_to_quaternion(rotation));
}

at::Tensor matrix_to_rotation_6d(const at::Tensor& rotation) {
  return at::cat({rotation.select(-1, 0), rotation.select(-1, 1)}, -1);
}

at::Tensor rotation_6d_to_matrix(const at::Tensor& d6) {
  const auto b1 = normalize(d6.narrow(-1, 0, 3));
  const auto a2 = d6.narrow(-1, 3, 3);
  const auto b2 = normalize(a2 - (b1 * a2).sum(-1, true) * b1);
  const auto b3 = at::cross(b1, b2, -1);
  return at::stack({b1, b2, b3}, -1);
}

at::Tensor heading_angle(const at::Tensor& rotation) {
  return at::atan2(rotation.select(-1, 2).select(-1, 0), rotation.select(-1, 2).select(-1, 2));
}

at::Tensor yaw_matrix(const at::Tensor& yaw) {
  const auto c = at::cos(yaw), s = at::sin(yaw);
  const auto o = at::zeros_like(yaw), l = at::ones_like(yaw);
  return at::stack({c, o, s, o, l, o, -s, o, c}, -1).unflatten(-1, {3, 3});
}

}  // namespace fusion
