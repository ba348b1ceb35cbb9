#include "data/sequence.h"

#include <gtest/gtest.h>

#include <random>

#include "core/rotation.h"

namespace fusion::data {
namespace {

using namespace body;
using Eigen::Vector3f;

Sequence random_sequence(int frames, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> n(0.0f, 0.5f);
  Sequence s;
  s.fps = 30;
  for (int f = 0; f < frames; ++f) {
    Pose p = Pose::rest();
    p.translation = Vector3f(n(rng), n(rng), n(rng));
    for (auto& aa : p.axis_angle) aa = Vector3f(n(rng), n(rng), n(rng));
    s.frames.push_back(p);
  }
  return s;
}

HandClip random_clip(int frames, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> n(0.0f, 0.5f);
  HandClip c;
  c.side = Side::kLeft;
  for (int f = 0; f < frames; ++f) {
    HandClip::Fingers fingers;
    for (auto& aa : fingers) aa = Vector3f(n(rng), n(rng), n(rng));
    c.frames.push_back(fingers);
  }
  return c;
}

void expect_equal(const Sequence& a, const Sequence& b) {
  ASSERT_EQ(a.num_frames(), b.num_frames());
  for (int f = 0; f < a.num_frames(); ++f) {
    EXPECT_EQ(a.frames[f].translation, b.frames[f].translation);
    for (int j = 0; j < kNumJoints; ++j)
      EXPECT_EQ(a.frames[f].axis_angle[j], b.frames[f].axis_angle[j]);
  }
}

TEST(SequenceTest, MirroringTwiceIsTheIdentity) {
  const Sequence s = random_sequence(10, 1);
  expect_equal(mirrored(mirrored(s)), s);
  const HandClip c = random_clip(10, 2);
  const HandClip twice = mirrored(mirrored(c));
  EXPECT_EQ(twice.side, c.side);
  for (int f = 0; f < c.num_frames(); ++f)
    for (int k = 0; k < kNumHandJoints; ++k) EXPECT_EQ(twice.frames[f][k], c.frames[f][k]);
}

TEST(SequenceTest, MirrorSwapsSidesAndReflectsAcrossX) {
  Sequence s = random_sequence(1, 3);
  const Sequence m = mirrored(s);
  EXPECT_EQ(m.frames[0].translation.x(), -s.frames[0].translation.x());
  EXPECT_EQ(m.frames[0].translation.y(), s.frames[0].translation.y());
  const Vector3f& l = s.frames[0].axis_angle[kLeftElbow];
  EXPECT_EQ(m.frames[0].axis_angle[kRightElbow], Vector3f(l.x(), -l.y(), -l.z()));
  const Vector3f& r = s.frames[0].axis_angle[kRightIndex2];
  EXPECT_EQ(m.frames[0].axis_angle[kLeftIndex2], Vector3f(r.x(), -r.y(), -r.z()));
  EXPECT_EQ(mirrored(random_clip(1, 4)).side, Side::kRight);
}

TEST(SequenceTest, TimeReversalTwiceIsTheIdentity) {
  const Sequence s = random_sequence(7, 5);
  const Sequence r = time_reversed(s);
  EXPECT_EQ(r.frames.front().translation, s.frames.back().translation);
  expect_equal(time_reversed(r), s);
  const HandClip c = random_clip(7, 6);
  const HandClip rc = time_reversed(time_reversed(c));
  for (int f = 0; f < c.num_frames(); ++f) EXPECT_EQ(rc.frames[f][3], c.frames[f][3]);
}

TEST(SequenceTest, ResamplingTo30FpsKeepsEveryFourthFrameOf120) {
  Sequence s = random_sequence(13, 7);
  s.fps = 120;
  const Sequence r = resampled(s, 30);
  ASSERT_EQ(r.num_frames(), 4);  // frames 0, 4, 8, 12
  EXPECT_EQ(r.fps, 30);
  for (int f = 0; f < 4; ++f) {
    EXPECT_LT((r.frames[f].translation - s.frames[4 * f].translation).norm(), 1e-6f);
    const auto a = axis_angle_to_matrix<float>(r.frames[f].axis_angle[5]);
    const auto b = axis_angle_to_matrix<float>(s.frames[4 * f].axis_angle[5]);
    EXPECT_LT((a - b).norm(), 1e-5f);
  }
}

TEST(SequenceTest, ResamplingInterpolatesBetweenFrames) {
  Sequence s;
  s.fps = 10;
  Pose a = Pose::rest(), b = Pose::rest();
  b.translation = Vector3f(1, 0, 0);
  b.axis_angle[3] = Vector3f(0, 1.0f, 0);
  s.frames = {a, b};
  const Sequence r = resampled(s, 20);
  ASSERT_EQ(r.num_frames(), 3);
  EXPECT_LT((r.frames[1].translation - Vector3f(0.5f, 0, 0)).norm(), 1e-6f);
  EXPECT_LT((r.frames[1].axis_angle[3] - Vector3f(0, 0.5f, 0)).norm(), 1e-6f);
}

TEST(SequenceTest, RoundedBvhFrameTimesAreNotResampled) {
  Sequence s = random_sequence(51, 8);
  s.fps = 1 / 0.0333333;
  EXPECT_EQ(resampled(s, 30).num_frames(), 51);
}

TEST(SequenceTest, WindowsPadByHoldingTheEnds) {
  const Sequence s = random_sequence(5, 9);
  const Sequence w = window_of(s, -2, 9);
  ASSERT_EQ(w.num_frames(), 9);
  EXPECT_EQ(w.frames[0].translation, s.frames[0].translation);
  EXPECT_EQ(w.frames[2].translation, s.frames[0].translation);
  EXPECT_EQ(w.frames[3].translation, s.frames[1].translation);
  EXPECT_EQ(w.frames[8].translation, s.frames[4].translation);
}

TEST(SequenceTest, HandFileSides) {
  Side side = Side::kRight;
  EXPECT_TRUE(hand_file_side("leftHand.bvh", &side));
  EXPECT_EQ(side, Side::kLeft);
  EXPECT_TRUE(hand_file_side("take_Right_Hand.bvh", &side));
  EXPECT_EQ(side, Side::kRight);
  EXPECT_FALSE(hand_file_side("dataset-2_raise-up-both-hands_normal_001.bvh", &side));
  EXPECT_FALSE(hand_file_side("dataset-2_raise-up-left-hand_active_001.bvh", &side));
  EXPECT_FALSE(hand_file_side("cup1.bvh", &side));
}

}  // namespace
}  // namespace fusion::data
