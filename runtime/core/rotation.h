// Rotation maths on Eigen types, for the allocation-free per-frame path.
//
// Conventions (the same everywhere in fusion, and in rotation_torch.h):
// - matrices act on column vectors (world = R * local);
// - axis-angle is a 3-vector whose direction is the axis and norm the angle in radians;
// - quaternions are stored (x, y, z, w);
// - 6D is the first two columns of the matrix, stacked: (R00, R10, R20, R01, R11, R21);
// - heading (yaw) is the rotation about +Y, the world's up axis.
// All functions are pure and thread-safe.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

namespace fusion {

template <typename S>
using Vec3 = Eigen::Matrix<S, 3, 1>;
template <typename S>
using Vec4 = Eigen::Matrix<S, 4, 1>;
template <typename S>
using Vec6 = Eigen::Matrix<S, 6, 1>;
template <typename S>
using Mat3 = Eigen::Matrix<S, 3, 3>;

// Rodrigues' formula, with a Taylor expansion near zero.
template <typename S>
Mat3<S> axis_angle_to_matrix(const Vec3<S>& axis_angle) {
  const S theta2 = axis_angle.squaredNorm();
  S a, b;  // R = I + a K + b K^2, K = [axis_angle]x
  if (theta2 < S(1e-12)) {
    a = S(1) - theta2 / S(6);
    b = S(0.5) - theta2 / S(24);
  } else {
    const S theta = std::sqrt(theta2);
    a = std::sin(theta) / theta;
    b = (S(1) - std::cos(theta)) / theta2;
  }
  Mat3<S> k;
  k << S(0), -axis_angle.z(), axis_angle.y(), axis_angle.z(), S(0), -axis_angle.x(),
      -axis_angle.y(), axis_angle.x(), S(0);
  return Mat3<S>::Identity() + a * k + b * (k * k);
}

// Angle in [0, pi]; the axis is arbitrary (zero vector) for the identity.
template <typename S>
Vec3<S> matrix_to_axis_angle(const Mat3<S>& rotation) {
  const Eigen::AngleAxis<S> aa(rotation);
  return aa.axis() * aa.angle();
}

template <typename S>
Vec4<S> matrix_to_quaternion(const Mat3<S>& rotation) {
  Eigen::Quaternion<S> q(rotation);
  if (q.w() < S(0)) q.coeffs() = -q.coeffs();
  return q.coeffs();  // Eigen stores (x, y, z, w)
}

// The quaternion need not be normalised.
template <typename S>
Mat3<S> quaternion_to_matrix(const Vec4<S>& xyzw) {
  return Eigen::Quaternion<S>(xyzw(3), xyzw(0), xyzw(1), xyzw(2)).normalized().toRotationMatrix();
}

template <typename S>
Vec4<S> axis_angle_to_quaternion(const Vec3<S>& axis_angle) {
  const S theta = axis_angle.norm();
  const S half = theta / S(2);
  const S k = theta < S(1e-6) ? S(0.5) - theta * theta / S(48) : std::sin(half) / theta;
  Vec4<S> q;
  q << axis_angle * k, std::cos(half);
  return q;
}

template <typename S>
Vec3<S> quaternion_to_axis_angle(const Vec4<S>& xyzw) {
  Vec4<S> q = xyzw.normalized();
  if (q(3) < S(0)) q = -q;
  const S sin_half = q.template head<3>().norm();
  const S angle = S(2) * std::atan2(sin_half, q(3));
  if (sin_half < S(1e-7)) return q.template head<3>() * (S(2) / q(3));
  return q.template head<3>() * (angle / sin_half);
}

template <typename S>
Vec6<S> matrix_to_rotation_6d(const Mat3<S>& rotation) {
  Vec6<S> d6;
  d6 << rotation.col(0), rotation.col(1);
  return d6;
}

// Gram-Schmidt on the two columns; any 6-vector with independent halves gives a rotation.
template <typename S>
Mat3<S> rotation_6d_to_matrix(const Vec6<S>& d6) {
  const Vec3<S> b1 = d6.template head<3>().normalized();
  const Vec3<S> a2 = d6.template tail<3>();
  const Vec3<S> b2 = (a2 - b1.dot(a2) * b1).normalized();
  Mat3<S> rotation;
  rotation << b1, b2, b1.cross(b2);
  return rotation;
}

// Yaw about +Y of the rotation's forward (+Z) axis, in radians; rotation = yaw * pitch * roll.
template <typename S>
S heading_angle(const Mat3<S>& rotation) {
  return std::atan2(rotation(0, 2), rotation(2, 2));
}

template <typename S>
Mat3<S> yaw_matrix(S yaw) {
  const S c = std::cos(yaw), s = std::sin(yaw);
  Mat3<S> r;
  r << c, S(0), s, S(0), S(1), S(0), -s, S(0), c;
  return r;
}

// Geodesic distance between two rotations, in radians.
template <typename S>
S rotation_angle_between(const Mat3<S>& a, const Mat3<S>& b) {
  const S cos_angle = ((a.transpose() * b).trace() - S(1)) / S(2);
  return std::acos(std::clamp(cos_angle, S(-1), S(1)));
}

}  // namespace fusion
