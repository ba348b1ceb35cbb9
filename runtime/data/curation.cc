#include "data/curation.h"

#include <algorithm>

#include "body/kinematics.h"

namespace fusion::data {
namespace {

using namespace body;
using Eigen::Vector3f;

// Distance from p to the segment a-b.
float segment_distance(const Vector3f& p, const Vector3f& a, const Vector3f& b) {
  const Vector3f ab = b - a;
  const float len2 = ab.squaredNorm();
  const float t = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0f, 1.0f) : 0.0f;
  return (p - (a + t * ab)).norm();
}

bool on_hand_or_forearm(int k, bool left) {
  const int wrist = left ? kLeftWrist : kRightWrist;
  const int elbow = left ? kLeftElbow : kRightElbow;
  const int first = left ? kLeftIndex1 : kRightIndex1;
  const int tips = left ? kLeftThumbTip : kRightThumbTip;
  return k == wrist || k == elbow || (k >= first && k < first + kNumHandJoints) ||
         (k >= tips && k < tips + 5);
}

}  // namespace

int ping_pong(int i, int n) {
  if (n <= 1) return 0;
  const int period = 2 * (n - 1);
  const int k = i % period;
  return k < n ? k : period - k;
}

Sequence merge_hands(const Sequence& body, const HandClip& right, int right_start,
                     const HandClip& left, int left_start) {
  Sequence out = body;
  out.has_hands = true;
  for (int f = 0; f < out.num_frames(); ++f) {
    Pose& pose = out.frames[static_cast<size_t>(f)];
    const auto& r =
        right.frames[static_cast<size_t>(ping_pong(right_start + f, right.num_frames()))];
    const auto& l = left.frames[static_cast<size_t>(ping_pong(left_start + f, left.num_frames()))];
    for (int k = 0; k < kNumHandJoints; ++k) {
      pose.axis_angle[kRightIndex1 + k] = r[k];
      pose.axis_angle[kLeftIndex1 + k] = mirror_axis_angle(l[k]);
    }
  }
  return out;
}

Sequence compose_arm(const Sequence& body, const Sequence& donor, Side side) {
  const bool left = side == Side::kLeft;
  std::array<int, 4 + kNumHandJoints> joints{};
  joints[0] = left ? kLeftCollar : kRightCollar;
  joints[1] = left ? kLeftShoulder : kRightShoulder;
  joints[2] = left ? kLeftElbow : kRightElbow;
  joints[3] = left ? kLeftWrist : kRightWrist;
  for (int k = 0; k < kNumHandJoints; ++k) joints[4 + k] = (left ? kLeftIndex1 : kRightIndex1) + k;
  Sequence out = body;
  out.has_hands = body.has_hands || donor.has_hands;
  const int n = std::min(body.num_frames(), donor.num_frames());
  for (int f = 0; f < n; ++f)
    for (const int j : joints)
      out.frames[static_cast<size_t>(f)].axis_angle[j] =
          donor.frames[static_cast<size_t>(f)].axis_angle[j];
  return out;
}

PenetrationTest::PenetrationTest(std::shared_ptr<const BodyModel> model)
    : model_(std::move(model)) {
  const auto& capsules = model_->capsules();
  for (const bool left : {true, false}) {
    std::vector<int> points;
    const int first = left ? kLeftIndex1 : kRightIndex1;
    const int tips = left ? kLeftThumbTip : kRightThumbTip;
    // Middle and distal joints and the tips: the knuckles sit in the palm by construction.
    for (int k = 0; k < kNumHandJoints; ++k)
      if (k % 3 != 0) points.push_back(first + k);
    for (int t = 0; t < 5; ++t) points.push_back(tips + t);
    for (size_t c = 0; c < capsules.size(); ++c) {
      // The hand's own capsules and the forearm: both ends from the elbow down.
      if (on_hand_or_forearm(capsules[c].a, left) && on_hand_or_forearm(capsules[c].b, left))
        continue;
      for (int p : points) pairs_.push_back({p, static_cast<int>(c)});
    }
  }
}

std::vector<float> PenetrationTest::depths(const Sequence& sequence, int stride) const {
  std::vector<float> out;
  FkFrame fk;
  const auto& capsules = model_->capsules();
  for (int f = 0; f < sequence.num_frames(); f += std::max(1, stride)) {
    forward_kinematics(*model_, sequence.frames[static_cast<size_t>(f)], &fk);
    float deepest = 0;
    for (const Pair& pair : pairs_) {
      const Capsule& c = capsules[static_cast<size_t>(pair.capsule)];
      const float depth = c.radius_m - segment_distance(fk.positions[pair.point], fk.positions[c.a],
                                                        fk.positions[c.b]);
      deepest = std::max(deepest, depth);
    }
    out.push_back(deepest);
  }
  return out;
}

PenetrationTest::Result PenetrationTest::check(const Sequence& merged,
                                               const std::vector<float>& baseline,
                                               float tolerance_m, int stride) const {
  Result result;
  const std::vector<float> d = depths(merged, stride);
  for (size_t i = 0; i < d.size(); ++i) {
    const float excess = d[i] - (i < baseline.size() ? baseline[i] : 0.0f);
    result.max_excess_m = std::max(result.max_excess_m, excess);
    if (excess > tolerance_m) ++result.frames;
  }
  return result;
}

MergeOutcome merge_random_hands(const Sequence& body, const std::vector<HandClip>& pool,
                                const PenetrationTest& test, const MergeParams& params,
                                std::mt19937_64& rng) {
  MergeOutcome best;
  int best_frames = -1;
  std::uniform_int_distribution<size_t> pick(0, pool.size() - 1);
  const std::vector<float> baseline = test.depths(body, params.check_stride);
  for (int draw = 0; draw < std::max(1, params.max_draws); ++draw) {
    const size_t r = pick(rng), l = pick(rng);
    std::uniform_int_distribution<int> start_r(0, std::max(0, pool[r].num_frames() - 1));
    std::uniform_int_distribution<int> start_l(0, std::max(0, pool[l].num_frames() - 1));
    const int rs = start_r(rng), ls = start_l(rng);
    Sequence merged = merge_hands(body, pool[r], rs, pool[l], ls);
    const PenetrationTest::Result check =
        test.check(merged, baseline, params.tolerance_m, params.check_stride);
    if (best_frames < 0 || check.frames < best_frames) {
      best.sequence = std::move(merged);
      best.right_clip = static_cast<int>(r);
      best.right_start = rs;
      best.left_clip = static_cast<int>(l);
      best.left_start = ls;
      best.depth_m = check.max_excess_m;
      best_frames = check.frames;
    }
    if (check.frames == 0) {
      best.rejected = draw;
      return best;
    }
  }
  best.rejected = std::max(1, params.max_draws);
  best.forced = true;
  return best;
}

}  // namespace fusion::data
