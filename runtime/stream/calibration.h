// How tall the user is, from the tracking alone, for apps that do not know.
//
// A session whose SessionOpen gives no body_height_m scales the default body to this estimate
// (Session::body_height_m()). The estimate is the standing head height: a high quantile of the
// head's height above the floor over the last seconds, while the head is upright (a walk bobs a
// few centimetres under it; a crouch, a bow or a look at the floor goes below it; a jump is
// brief), over the head height of the prior's mean standing pose. The hands' reach bounds it
// from below: wrists further apart than the default body's T-pose span, scaled, mean a larger
// body (a user asked to stretch their arms out gives the estimate at once).
//
// Heights are kept per bucket of 1/100 of the history (the highest upright head in it, the
// smallest wrist span, so one bad frame counts for one bucket at most), in a fixed ring: no
// allocation per frame. The estimate follows its target quickly while the session settles
// (the first settle_s after its first head), then slowly and at a bounded rate: it never jumps.
#pragma once

#include <array>
#include <cstdint>

#include "stream/observation.h"

namespace fusion::stream {

struct CalibrationParams {
  bool enabled = true;        // off: the default body's height unless SessionOpen gives one
  double history_s = 10;      // the heights the quantile looks back over
  double quantile = 0.9;      // of the upright head heights in the history
  double settle_s = 5;        // after the first head, it follows its target this long
  double settle_tau_s = 0.5;  // with this time constant,
  double tau_s = 10;          // then with this one
  double max_rate = 0.005;    // and by at most this fraction of the height a second
  double upright_deg = 30;    // a head tilted further from upright does not count
  // The quantile over the prior's standing head height, for a body of the default's size: the
  // median over 10 validation takes of 5 categories (the mean pose stands a little lower than
  // people do when they walk upright). 1% of height is 1.6 cm at the feet.
  double head_over_standing = 1.0065;
};

class HeightEstimator {
 public:
  // standing_head_m: the head joint's height above the floor in the prior's standing pose;
  // rest_span_m: the wrists' distance in the rest (T) pose; eye_offset: the eyes' midpoint
  // from the head joint in the head's frame; body_height_m: the height. All the default body's.
  HeightEstimator(const CalibrationParams& params, float standing_head_m, float rest_span_m,
                  const Eigen::Vector3f& eye_offset, float body_height_m);

  // One observation at the user's size (floor at y = 0; to_observation at scale 1, whose head
  // is the view less the default body's eye offset: the estimator puts the user's in), in time
  // order.
  void observe(const Observation& o);

  // The user's size over the default body's: 1 before any head.
  float scale() const { return scale_; }
  float height_m() const { return scale_ * body_height_m_; }
  // What the estimate is heading for (the quantile and the bound now), for inspection.
  float target_scale() const { return target_; }

 private:
  static constexpr int kBuckets = 100;
  struct Bucket {
    int64_t index = -1;  // time / bucket length; -1 empty
    float head = -1;     // highest upright head, metres; < 0 none
    float span = -1;     // smallest wrist-to-wrist distance, metres; < 0 none
  };
  float target() const;

  CalibrationParams params_;
  float standing_head_m_, rest_span_m_;
  Eigen::Vector3f eye_offset_;
  float body_height_m_;
  int64_t bucket_us_;
  float cos_upright_;
  std::array<Bucket, kBuckets> ring_{};
  int64_t first_us_ = -1, last_us_ = -1;
  float scale_ = 1, target_ = 1;
};

}  // namespace fusion::stream
