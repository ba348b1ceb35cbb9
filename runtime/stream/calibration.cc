#include "stream/calibration.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace fusion::stream {

HeightEstimator::HeightEstimator(const CalibrationParams& params, float standing_head_m,
                                 float rest_span_m, const Eigen::Vector3f& eye_offset,
                                 float body_height_m)
    : params_(params),
      standing_head_m_(standing_head_m),
      rest_span_m_(rest_span_m),
      eye_offset_(eye_offset),
      body_height_m_(body_height_m),
      bucket_us_(std::max<int64_t>(1, std::llround(params.history_s * 1e6 / kBuckets))),
      cos_upright_(static_cast<float>(std::cos(params.upright_deg * std::numbers::pi / 180))) {}

void HeightEstimator::observe(const Observation& o) {
  if (!(o.parts & kPartHead) || o.time_us < last_us_) return;
  const int64_t index = o.time_us / bucket_us_;
  Bucket& b = ring_[static_cast<size_t>(index % kBuckets)];
  if (b.index != index) b = Bucket{index, -1, -1};
  // The head joint's up axis (its rotation's y column) against the world's.
  if (o.head_rotation(1, 1) >= cos_upright_) {
    // The head joint under the view at the size estimated so far: the eyes sit scale times the
    // default body's offset from it.
    const float head = o.head.y() + (1 - scale_) * (o.head_rotation * eye_offset_).y();
    b.head = std::max(b.head, head);
  }
  if ((o.parts & kPartLeftWrist) && (o.parts & kPartRightWrist)) {
    const float span = (o.wrist[0] - o.wrist[1]).norm();
    b.span = b.span < 0 ? span : std::min(b.span, span);
  }
  const float goal = target();
  if (goal <= 0) return;  // no upright head yet
  if (first_us_ < 0) {
    // The first estimate is taken as it is: nothing was answered at another size before it.
    first_us_ = o.time_us;
    scale_ = target_ = goal;
    last_us_ = o.time_us;
    return;
  }
  target_ = goal;
  const double dt = static_cast<double>(o.time_us - last_us_) * 1e-6;
  last_us_ = o.time_us;
  const bool settling = static_cast<double>(o.time_us - first_us_) * 1e-6 < params_.settle_s;
  const double tau = std::max(1e-3, settling ? params_.settle_tau_s : params_.tau_s);
  double step = (goal - scale_) * (1 - std::exp(-dt / tau));
  if (!settling) {
    const double most = params_.max_rate * scale_ * dt;
    step = std::clamp(step, -most, most);
  }
  scale_ = static_cast<float>(scale_ + step);
}

float HeightEstimator::target() const {
  // The buckets still inside the history, relative to the newest.
  int64_t newest = -1;
  for (const Bucket& b : ring_) newest = std::max(newest, b.index);
  std::array<float, kBuckets> heads{};
  int n = 0;
  float span = -1;
  for (const Bucket& b : ring_) {
    if (b.index < 0 || b.index <= newest - kBuckets) continue;
    if (b.head >= 0) heads[static_cast<size_t>(n++)] = b.head;
    span = std::max(span, b.span);
  }
  if (n == 0) return -1;
  const auto k = static_cast<ptrdiff_t>(std::lround(params_.quantile * (n - 1)));
  std::nth_element(heads.begin(), heads.begin() + k, heads.begin() + n);
  const float from_head = heads[static_cast<size_t>(k)] /
                          (standing_head_m_ * static_cast<float>(params_.head_over_standing));
  const float from_span = span > 0 ? span / rest_span_m_ : 0;
  return std::max(from_head, from_span);
}

}  // namespace fusion::stream
