#include "stream/smoothing.h"

#include <cmath>

#include "core/rotation.h"

namespace fusion::stream {

namespace {

using Eigen::Quaternionf;

// The One Euro filter's smoothing factor for a cutoff over a step of dt seconds.
float smoothing_factor(double cutoff_hz, double dt) {
  const double tau = 1 / (2 * M_PI * cutoff_hz);
  return static_cast<float>(1 / (1 + tau / dt));
}

Quaternionf to_quaternion(const Eigen::Vector3f& axis_angle) {
  return Quaternionf(axis_angle_to_quaternion<float>(axis_angle));  // (x, y, z, w) both
}

}  // namespace

body::Pose PoseFilter::filter(const body::Pose& pose, float head_speed, int64_t time_us,
                              const SmoothingParams& params) {
  body::Pose out = pose;
  if (!params.enabled) return out;
  if (last_us_ < 0) {
    for (auto& stage : value_)
      for (int j = 0; j < kSmoothedJoints; ++j) stage[j] = to_quaternion(pose.axis_angle[j]);
    last_us_ = time_us;
    return out;
  }
  const double dt = static_cast<double>(time_us - last_us_) * 1e-6;
  if (dt > 0) last_us_ = time_us;
  const double cutoff = params.min_cutoff_hz + params.beta * std::abs(head_speed);
  const float a = dt > 0 ? smoothing_factor(kStages * cutoff, dt) : 0.0f;
  for (int j = 0; j < kSmoothedJoints; ++j) {
    if (dt > 0) {
      Quaternionf input = to_quaternion(pose.axis_angle[j]);
      for (auto& stage : value_) {
        stage[j] = stage[j].slerp(a, input).normalized();
        input = stage[j];
      }
    }
    out.axis_angle[j] = quaternion_to_axis_angle<float>(value_[kStages - 1][j].coeffs());
  }
  return out;
}

}  // namespace fusion::stream
