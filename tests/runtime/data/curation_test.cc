#include "data/curation.h"

#include <gtest/gtest.h>

#include <random>
#include <set>

#include "core/rotation.h"

namespace fusion::data {
namespace {

using namespace body;
using Eigen::Vector3f;

std::shared_ptr<const BodyModel> model() { return BodyModel::default_body(); }

Sequence walking_body(int frames) {
  std::mt19937_64 rng(11);
  std::normal_distribution<float> n(0.0f, 0.2f);
  Sequence s;
  for (int f = 0; f < frames; ++f) {
    Pose p = Pose::rest();
    p.translation = Vector3f(0, 0.95f, 0.03f * f);
    for (int j = 0; j < kNumJoints; ++j) p.axis_angle[j] = Vector3f(n(rng), n(rng), n(rng));
    s.frames.push_back(p);
  }
  return s;
}

HandClip hand_clip(int frames, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> n(0.0f, 0.3f);
  HandClip c;
  c.name = "clip" + std::to_string(seed);
  for (int f = 0; f < frames; ++f) {
    HandClip::Fingers fingers;
    for (auto& aa : fingers) aa = Vector3f(n(rng), n(rng), n(rng));
    c.frames.push_back(fingers);
  }
  return c;
}

TEST(CurationTest, PingPongNeverJumps) {
  const int expected[] = {0, 1, 2, 3, 2, 1, 0, 1, 2};
  for (int i = 0; i < 9; ++i) EXPECT_EQ(ping_pong(i, 4), expected[i]);
  EXPECT_EQ(ping_pong(5, 1), 0);
}

TEST(CurationTest, AComposedArmIsTheDonorsAndTheRestTheBodys) {
  const Sequence body = walking_body(12);
  Sequence donor = walking_body(15);  // the same draws as the body's: turned, to tell them apart
  for (Pose& p : donor.frames)
    for (Vector3f& aa : p.axis_angle) aa += Vector3f(0.1f, -0.2f, 0.3f);
  const int left_arm[] = {kLeftCollar, kLeftShoulder, kLeftElbow, kLeftWrist};
  for (const Side side : {Side::kLeft, Side::kRight}) {
    const Sequence composed = compose_arm(body, donor, side);
    ASSERT_EQ(composed.num_frames(), body.num_frames());
    std::set<int> arm;
    for (const int j : left_arm) arm.insert(side == Side::kLeft ? j : j + 1);  // right follows left
    for (int k = 0; k < kNumHandJoints; ++k)
      arm.insert((side == Side::kLeft ? kLeftIndex1 : kRightIndex1) + k);
    ASSERT_EQ(arm.size(), 19u);
    for (int f = 0; f < composed.num_frames(); ++f) {
      EXPECT_EQ(composed.frames[f].translation, body.frames[f].translation);
      for (int j = 0; j < kNumJoints; ++j)
        EXPECT_EQ(composed.frames[f].axis_angle[j],
                  (arm.count(j) ? donor : body).frames[f].axis_angle[j])
            << "frame " << f << ", joint " << j;
    }
  }
  // A shorter donor: the frames past its end stay the body's.
  donor.frames.resize(5);
  const Sequence shorter = compose_arm(body, donor, Side::kLeft);
  EXPECT_EQ(shorter.frames[4].axis_angle[kLeftShoulder], donor.frames[4].axis_angle[kLeftShoulder]);
  EXPECT_EQ(shorter.frames[8].axis_angle[kLeftShoulder], body.frames[8].axis_angle[kLeftShoulder]);
}

TEST(CurationTest, MergedClipKeepsTheBodysWristsExactly) {
  const Sequence body = walking_body(20);
  const HandClip right = hand_clip(7, 1), left = hand_clip(9, 2);
  const Sequence merged = merge_hands(body, right, 3, left, 5);
  ASSERT_EQ(merged.num_frames(), body.num_frames());
  EXPECT_TRUE(merged.has_hands);
  for (int f = 0; f < merged.num_frames(); ++f) {
    const Pose& m = merged.frames[f];
    const Pose& b = body.frames[f];
    EXPECT_EQ(m.translation, b.translation);
    // Root, body, wrists, jaw and eyes: every joint before the fingers, bit for bit.
    for (int j = 0; j < kLeftIndex1; ++j) EXPECT_EQ(m.axis_angle[j], b.axis_angle[j]) << j;
    for (int k = 0; k < kNumHandJoints; ++k) {
      EXPECT_EQ(m.axis_angle[kRightIndex1 + k], right.frames[ping_pong(3 + f, 7)][k]);
      EXPECT_EQ(m.axis_angle[kLeftIndex1 + k],
                mirror_axis_angle(left.frames[ping_pong(5 + f, 9)][k]));
    }
  }
}

// The right arm folded so that the hand goes into the chest.
Sequence hand_in_chest() {
  Sequence s;
  Pose p = Pose::rest();
  p.axis_angle[kRightShoulder] = Vector3f(0, static_cast<float>(M_PI / 2), 0);  // arm forward
  p.axis_angle[kRightElbow] = Vector3f(0, static_cast<float>(2.6), 0);          // back to the chest
  s.frames = {p};
  return s;
}

TEST(CurationTest, PenetrationTestFindsFingersInTheChest) {
  const PenetrationTest test(model());
  Sequence rest;
  rest.frames = {Pose::rest()};
  EXPECT_EQ(test.depths(rest)[0], 0.0f);
  const Sequence folded = hand_in_chest();
  EXPECT_GT(test.depths(folded)[0], 0.02f);
  // Judged against the body's own hands, the same body adds no penetration...
  EXPECT_EQ(test.check(folded, test.depths(folded), 0.01f).frames, 0);
  // ...while fingers that go deeper than a body without them do.
  EXPECT_EQ(test.check(folded, test.depths(rest), 0.01f).frames, 1);
}

TEST(CurationTest, RandomMergesRejectPenetratingDraws) {
  const PenetrationTest test(model());
  Sequence body;
  Pose p = Pose::rest();
  // Right arm hanging by the thigh.
  p.axis_angle[kRightShoulder] = Vector3f(0, 0, static_cast<float>(M_PI / 2));
  body.frames.assign(10, p);
  // Two clips: fingers at rest, and fingers curled hard into the thigh (the whole hand flexed).
  HandClip flat = hand_clip(10, 3);
  for (auto& f : flat.frames) f.fill(Vector3f::Zero());
  HandClip curled = flat;
  for (auto& f : curled.frames)
    for (int k = 0; k < kNumHandJoints; ++k) f[k] = Vector3f(0, 0, k % 3 == 0 ? 1.2f : 1.5f);
  const std::vector<HandClip> pool = {curled, flat};
  const auto curled_depth =
      test.check(merge_hands(body, curled, 0, flat, 0), test.depths(body), 0.01f);
  ASSERT_GT(curled_depth.frames, 0)
      << "the curled clip must penetrate for this test to mean anything";
  std::mt19937_64 rng(5);
  MergeParams params;
  int rejected = 0;
  for (int trial = 0; trial < 20; ++trial) {
    const MergeOutcome m = merge_random_hands(body, pool, test, params, rng);
    EXPECT_FALSE(m.forced);
    EXPECT_EQ(m.right_clip, 1) << "a penetrating right hand was kept";
    EXPECT_LE(m.depth_m, params.tolerance_m);
    rejected += m.rejected;
  }
  EXPECT_GT(rejected, 0);
}

}  // namespace
}  // namespace fusion::data
