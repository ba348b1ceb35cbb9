// Smoothing of the window's pose before the correction: the answers' joints between ticks.
//
// Each tick re-solves the window from noise, and the joints no tracker sees (legs, trunk) land a
// little differently each time: the answered stream is a staircase, flat between ticks and a
// jump at each, and its jerk is many times the capture's even for a person standing still.
// `PoseFilter` filters each joint's local rotation as a One Euro filter does (Casiez, Roussel and
// Vogel, CHI 2012): a low cutoff while the person is still, which takes out the tick-to-tick
// disagreement, rising with how fast they move so that a walker's legs keep up. How fast is the
// tracked head's speed, not the joints' own: the answered joints jump at every tick, which a
// speed taken from them sees as motion, and the window's newest frames, where the prior guesses
// most, move even when the person stands (taken from the window, the standing wave's legs came
// out with twice the jerk and 27% more error than at a fixed cutoff). It is three one-pole
// stages in a row, each at three times the cutoff: the same lag as one stage, but a step comes
// out with continuous velocity and acceleration. It runs before the correction, so the tracked
// head, wrists and fingertips are met exactly as before; the finger joints are not filtered
// (the correction sets them from the tracked hand).
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <cstdint>

#include "body/kinematics.h"
#include "body/skeleton.h"

namespace fusion::stream {

// On by default since stop 32, at 1 Hz rising by 10 Hz per m/s of the head's speed (chosen on
// the validation split: the top-level README, "Answers that do not shake").
struct SmoothingParams {
  bool enabled = true;
  double min_cutoff_hz = 1.0;  // the cutoff while the head stands still
  double beta = 10.0;          // cutoff Hz added per m/s of the head's speed
};

// The joints filtered: the body's (root, legs, trunk, arms, jaw and eyes), not the fingers.
inline constexpr int kSmoothedJoints = body::kLeftIndex1;

class PoseFilter {
 public:
  // The filtered pose at time_us, `head_speed` the tracked head's speed then (m/s). The first
  // call (and the first after reset()) passes the pose through; a time at or before the last
  // one's gives the last answer's rotations with this pose's translation.
  body::Pose filter(const body::Pose& pose, float head_speed, int64_t time_us,
                    const SmoothingParams& params);
  void reset() { last_us_ = -1; }

 private:
  static constexpr int kStages = 3;
  std::array<std::array<Eigen::Quaternionf, kSmoothedJoints>, kStages> value_;
  int64_t last_us_ = -1;
};

}  // namespace fusion::stream
