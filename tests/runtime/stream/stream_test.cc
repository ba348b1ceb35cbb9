#include <gtest/gtest.h>
#include <torch/torch.h>

#include <map>

#include "body/skeleton.h"
#include "core/rotation.h"
#include "core/rotation_torch.h"
#include "diffusion/config.h"
#include "motion/features.h"
#include "stream/calibration.h"
#include "stream/correction.h"
#include "stream/observation.h"
#include "stream/smoothing.h"
#include "stream/solver.h"
#include "stream/xr.h"
#include "support/test_prior.h"

namespace fusion::stream {
namespace {

using Eigen::Matrix3f;
using Eigen::Vector3f;

constexpr uint32_t kVr =
    kPartHead | kPartLeftWrist | kPartRightWrist | kPartLeftFingertips | kPartRightFingertips;

// A pose with bent arms, fingers and a turned head, placed in the room.
body::Pose test_pose(float amount = 1.0f) {
  body::Pose p = body::Pose::rest();
  // Standing on the floor (y = 0), somewhere in the room.
  p.translation = Vector3f(0.3f, body::BodyModel::default_body()->pelvis_height_m(), -0.5f);
  p.axis_angle[0] = Vector3f(0, 0.6f, 0) * amount;
  p.axis_angle[body::kLeftShoulder] = Vector3f(0.2f, 0.3f, -0.9f) * amount;
  p.axis_angle[body::kRightShoulder] = Vector3f(-0.1f, -0.4f, 0.8f) * amount;
  p.axis_angle[body::kLeftElbow] = Vector3f(0, 1.1f, 0) * amount;
  p.axis_angle[body::kRightElbow] = Vector3f(0, -0.9f, 0) * amount;
  p.axis_angle[body::kHead] = Vector3f(0.2f, 0.3f, 0) * amount;
  for (int j = body::kLeftIndex1; j < body::kNumJoints; ++j)
    p.axis_angle[j] = Vector3f(0, 0, (j % 3 + 1) * 0.25f) * amount;
  return p;
}

float rotation_error(const Matrix3f& a, const Matrix3f& b) {
  return rotation_angle_between<float>(a, b);
}

TEST(Xr, ConventionsRoundTripAndLookAlongZ) {
  const Matrix3f r = axis_angle_to_matrix<float>(Vector3f(0.3f, -0.7f, 0.2f));
  EXPECT_TRUE(head_from_xr(head_to_xr(r)).isApprox(r, 1e-5f));
  EXPECT_TRUE(hand_from_xr(hand_to_xr(r, true), true).isApprox(r, 1e-5f));
  EXPECT_TRUE(hand_from_xr(hand_to_xr(r, false), false).isApprox(r, 1e-5f));
  // The rest head looks along +Z: the view's -Z axis.
  const Vector3f forward = head_to_xr(Matrix3f::Identity()) * Vector3f(0, 0, -1);
  EXPECT_TRUE(forward.isApprox(Vector3f::UnitZ(), 1e-5f));
  // Rest left hand: the joint's -Z points along the bone (+X), +Y out of the back (up).
  const Eigen::Quaternionf left = hand_to_xr(Matrix3f::Identity(), true);
  EXPECT_TRUE((left * Vector3f(0, 0, -1)).isApprox(Vector3f::UnitX(), 1e-5f));
  EXPECT_TRUE((left * Vector3f::UnitY()).isApprox(Vector3f::UnitY(), 1e-5f));
}

TEST(Observation, TrackerInputRecoversTheBody) {
  const auto model = body::BodyModel::default_body();
  body::FkFrame fk;
  body::forward_kinematics(*model, test_pose(), &fk);
  const uint32_t parts = kPartHead | kPartLeftHandJoints | kPartRightHandJoints;
  const Observation o = to_observation(tracker_input(*model, fk, parts, 5, 1.2f), *model, 1.2f);
  EXPECT_TRUE(o.head.isApprox(fk.positions[body::kHead], 1e-5f));
  EXPECT_LT(rotation_error(o.head_rotation, fk.rotations[body::kHead]), 1e-4f);
  // Wrists and fingertips filled from the hand joints.
  EXPECT_TRUE(o.parts & kPartLeftWrist);
  EXPECT_TRUE(o.parts & kPartRightFingertips);
  EXPECT_TRUE(o.wrist[1].isApprox(fk.positions[body::kRightWrist], 1e-5f));
  EXPECT_TRUE(o.fingertips[7].isApprox(fk.positions[body::kNumJoints + 7], 1e-5f));
  EXPECT_LT(rotation_error(o.fingers[0][4], fk.rotations[body::kLeftIndex1 + 4]), 1e-4f);
}

TEST(Observation, ExtrapolatedCarriesPositionsAndTurnsOn) {
  Observation before, now;
  before.time_us = 0;
  now.time_us = 20'000;
  before.parts = now.parts = kPartHead | kPartLeftWrist;
  before.head = Vector3f(0, 1.6f, 0);
  now.head = Vector3f(0.02f, 1.6f, 0);  // 1 m/s along x
  before.head_rotation = Matrix3f::Identity();
  now.head_rotation = axis_angle_to_matrix<float>(Vector3f(0, 0.1f, 0));  // 5 rad/s about y
  now.wrist[0] = Vector3f(0.3f, 1, 0);  // held: no earlier wrist... given, but not moving
  before.wrist[0] = now.wrist[0];
  const Observation later = extrapolated(now, before, 60'000);
  EXPECT_EQ(later.time_us, 60'000);
  EXPECT_TRUE(later.head.isApprox(Vector3f(0.06f, 1.6f, 0), 1e-5f));
  EXPECT_LT(rotation_error(later.head_rotation, axis_angle_to_matrix<float>(Vector3f(0, 0.3f, 0))),
            1e-5f);
  EXPECT_TRUE(later.wrist[0].isApprox(now.wrist[0]));
  // Nothing to go on: held.
  EXPECT_TRUE(extrapolated(now, now, 60'000).head.isApprox(now.head));
}

TEST(ObservationBuffer, InterpolatesHoldsAndForgets) {
  ObservationBuffer buffer(1'000'000);
  Observation a, b;
  a.time_us = 0;
  a.parts = kPartHead | kPartLeftWrist;
  a.head = Vector3f(0, 1.6f, 0);
  b.time_us = 100'000;
  b.parts = kPartHead;  // the wrist was lost
  b.head = Vector3f(1, 1.6f, 0);
  ASSERT_TRUE(buffer.push(a));
  ASSERT_TRUE(buffer.push(b));
  EXPECT_FALSE(buffer.push(a));  // older than the newest
  const Observation mid = buffer.sample(25'000, 250'000);
  EXPECT_TRUE(mid.parts & kPartHead);
  EXPECT_NEAR(mid.head.x(), 0.25f, 1e-5f);
  EXPECT_TRUE(mid.parts & kPartLeftWrist);  // held, within half the gap
  EXPECT_FALSE(buffer.sample(400'000, 250'000).parts & kPartLeftWrist);
  EXPECT_FALSE(buffer.sample(50'000, 60'000).parts & kPartHead);  // too far from both
  Observation c = b;
  c.time_us = 2'000'000;
  ASSERT_TRUE(buffer.push(c));
  EXPECT_EQ(buffer.oldest().time_us, 2'000'000);
}

// The mean norm of the third difference of a sequence, per step.
double jerk_of(const std::vector<float>& x) {
  double sum = 0;
  for (size_t i = 3; i < x.size(); ++i)
    sum += std::abs(x[i] - 3 * x[i - 1] + 3 * x[i - 2] - x[i - 3]);
  return sum / static_cast<double>(x.size() - 3);
}

TEST(PoseFilter, TakesOutTickStepsOfAStandingBodyAndKeepsUpWithAWalkersLegs) {
  SmoothingParams params;
  params.enabled = true;
  constexpr int64_t kStepUs = 11111;  // 90 Hz answers
  const int joint = body::kLeftKnee;
  // A person who stands, whose knee each tick puts 0.1 rad elsewhere (a tick every 9 answers),
  // and one who walks at 1.3 m/s, whose knee swings at 1 Hz through +-0.6 rad: as answered and as
  // filtered.
  for (const bool walking : {false, true}) {
    PoseFilter filter;
    std::vector<float> raw, filtered;
    double worst_lag = 0;
    for (int i = 0; i < 360; ++i) {
      const double t = static_cast<double>(i * kStepUs) * 1e-6;
      const auto angle =
          static_cast<float>(walking ? 0.6 * std::sin(2 * M_PI * t) : ((i / 9) % 2 ? 0.05 : -0.05));
      body::Pose pose = body::Pose::rest();
      pose.axis_angle[joint] = Vector3f(angle, 0, 0);
      pose.axis_angle[body::kLeftIndex1] = Vector3f(0, 0, angle);  // fingers pass through
      const body::Pose out = filter.filter(pose, walking ? 1.3f : 0.0f, i * kStepUs, params);
      EXPECT_EQ(out.axis_angle[body::kLeftIndex1], pose.axis_angle[body::kLeftIndex1]);
      raw.push_back(angle);
      filtered.push_back(out.axis_angle[joint].x());
      if (i >= 90) worst_lag = std::max<double>(worst_lag, std::abs(filtered.back() - angle));
    }
    if (walking) {
      EXPECT_LT(worst_lag, 0.1) << "a walker's knee is left behind";
    } else {
      EXPECT_LT(jerk_of(filtered), 0.05 * jerk_of(raw)) << "the tick steps come through";
    }
  }
}

TEST(PoseFilter, PassesThroughWhenOffOrFirstAndHoldsOnAnOldTime) {
  SmoothingParams params;
  body::Pose a = body::Pose::rest(), b = body::Pose::rest();
  b.axis_angle[body::kPelvis] = Vector3f(0, 1.0f, 0);
  PoseFilter filter;
  // Off: every pose as given.
  params.enabled = false;
  EXPECT_EQ(filter.filter(b, 0, 0, params).axis_angle[0], b.axis_angle[0]);
  params.enabled = true;
  EXPECT_TRUE(filter.filter(a, 0, 0, params).axis_angle[0].isZero());  // the first passes
  const Vector3f moved = filter.filter(b, 0, 11111, params).axis_angle[0];
  EXPECT_GT(moved.y(), 0.0f);
  EXPECT_LT(moved.y(), 0.5f);  // part of the way
  // A time before the last gives the last answer.
  EXPECT_TRUE(filter.filter(a, 0, 5000, params).axis_angle[0].isApprox(moved));
  filter.reset();
  EXPECT_EQ(filter.filter(b, 0, 20000, params).axis_angle[0], b.axis_angle[0]);
}

TEST(Correction, ReachesTheTrackedPartsFromAnyPose) {
  const auto model = body::BodyModel::default_body();
  body::FkFrame truth;
  body::forward_kinematics(*model, test_pose(), &truth);
  const Observation target = to_observation(tracker_input(*model, truth, kVr, 0), *model, 1.0f);
  body::Pose base = test_pose(0.3f);  // far from the target
  base.translation += Vector3f(-0.2f, 0.02f, 0.2f);
  const body::Pose out = correct(*model, base, target, {1.0f, 1.0f});
  body::FkFrame fk;
  body::forward_kinematics(*model, out, &fk);
  EXPECT_LT((fk.positions[body::kHead] - truth.positions[body::kHead]).norm(), 0.05f);
  EXPECT_LT(rotation_error(fk.rotations[body::kHead], truth.rotations[body::kHead]), 1e-3f);
  for (int w : {body::kLeftWrist, body::kRightWrist}) {
    EXPECT_LT((fk.positions[w] - truth.positions[w]).norm(), 0.002f) << w;
    EXPECT_LT(rotation_error(fk.rotations[w], truth.rotations[w]), 1e-3f) << w;
  }
  for (int k = body::kNumJoints; k < body::kNumKeypoints; ++k)
    EXPECT_LT((fk.positions[k] - truth.positions[k]).norm(), 0.015f) << k;
  // The legs are the base's.
  EXPECT_TRUE(out.axis_angle[body::kLeftKnee].isApprox(base.axis_angle[body::kLeftKnee]));
}

TEST(Correction, FullHandsSetTheFingersAndLostHandsLeaveTheArms) {
  const auto model = body::BodyModel::default_body();
  body::FkFrame truth;
  body::forward_kinematics(*model, test_pose(), &truth);
  Observation target = to_observation(
      tracker_input(*model, truth, kPartHead | kPartLeftHandJoints | kPartRightHandJoints, 0),
      *model, 1.0f);
  body::Pose out = correct(*model, test_pose(0.3f), target, {1.0f, 1.0f});
  body::FkFrame fk;
  body::forward_kinematics(*model, out, &fk);
  for (int j = body::kLeftIndex1; j < body::kNumJoints; ++j)
    EXPECT_LT(rotation_error(fk.rotations[j], truth.rotations[j]), 2e-3f) << j;
  target.parts = kPartHead;
  const body::Pose base = test_pose(0.3f);
  out = correct(*model, base, target, {1.0f, 1.0f});
  EXPECT_TRUE(out.axis_angle[body::kLeftElbow].isApprox(base.axis_angle[body::kLeftElbow]));
}

TEST(Correction, ReachBringsHandSitesToTheirPartners) {
  const auto model = body::BodyModel::default_body();
  const body::Pose base = test_pose(0.5f);
  auto site = [&](const char* name) {
    const int s = model->find_site(name);
    EXPECT_GE(s, 0) << name;
    return s;
  };
  auto distance = [&](const body::Pose& p, int a, int b) {
    body::FkFrame fk;
    body::forward_kinematics(*model, p, &fk);
    auto at = [&](int i) {
      const body::ContactSite& c = model->contact_sites()[static_cast<size_t>(i)];
      return Vector3f(fk.positions[c.joint] + fk.rotations[c.joint] * c.offset);
    };
    return (at(a) - at(b)).norm();
  };
  const int lp = site("left_palm"), rp = site("right_palm");
  const int head = site("top_of_head");
  // Two hands meet; a hand reaches the head; both in one call, each hand once.
  const SiteContact clap[] = {{lp, rp, 1.0f}};
  EXPECT_GT(distance(base, lp, rp), 0.2f);
  EXPECT_LT(distance(reach(*model, base, clap), lp, rp), 0.01f);
  const SiteContact both[] = {{rp, head, 1.0f}, {lp, rp, 1.0f}};
  const body::Pose touched = reach(*model, base, both);
  EXPECT_LT(distance(touched, rp, head), 0.01f);
  // Half weight: part of the way. Zero weight, or no hand involved: the pose as it was.
  const SiteContact half[] = {{lp, rp, 0.5f}};
  const float part = distance(reach(*model, base, half), lp, rp);
  EXPECT_GT(part, 0.02f);
  EXPECT_LT(part, distance(base, lp, rp));
  const SiteContact none[] = {{lp, rp, 0.0f}, {head, site("left_knee"), 1.0f}};
  const body::Pose same = reach(*model, base, none);
  for (int j = 0; j < body::kNumJoints; ++j)
    EXPECT_TRUE(same.axis_angle[j].isApprox(base.axis_angle[j]));
  // The legs and the head are never moved.
  EXPECT_TRUE(touched.axis_angle[body::kLeftKnee].isApprox(base.axis_angle[body::kLeftKnee]));
  EXPECT_TRUE(touched.axis_angle[body::kHead].isApprox(base.axis_angle[body::kHead]));
}

class SolverTest : public ::testing::Test {
 protected:
  SolverTest() {
    torch::manual_seed(3);
    // The untrained prior: every window decodes as a body standing at the window's origin, and
    // the correction does the tracking.
    StreamParams params;
    params.window = 30;
    model_ = std::make_unique<StreamModel>(testing::standing_prior(0.1),
                                           body::BodyModel::default_body(), params);
    body::forward_kinematics(model_->body(), test_pose(), &truth_);
  }
  BodyFrame send(Session& s, int64_t t, uint32_t parts = kVr) {
    return s.observe(tracker_input(model_->body(), truth_, parts, t), t);
  }
  std::unique_ptr<StreamModel> model_;
  body::FkFrame truth_;
};

TEST_F(SolverTest, AnswersEveryFrameAndSlidesTheWindow) {
  Session s(*model_, 0, 1);
  EXPECT_FALSE(s.due());
  BodyFrame first = send(s, 0);
  // Before any window: standing under the head, arms reaching the wrists.
  EXPECT_LT((first.keypoints[body::kLeftWrist] - truth_.positions[body::kLeftWrist]).norm(), 0.01f);
  EXPECT_EQ(first.targets.size(), 13u);
  EXPECT_TRUE(s.due());
  Session* batch[] = {&s};
  TickStats t = tick(*model_, batch, 2, 0);
  EXPECT_EQ(t.sessions, 1);
  EXPECT_EQ(t.steps, 2);
  EXPECT_FALSE(s.due());
  for (int i = 1; i <= 3; ++i) send(s, i * kFrameUs);
  EXPECT_TRUE(s.due());  // a hop of new frames
  t = tick(*model_, batch, 1, 4 * kFrameUs);
  EXPECT_EQ(t.sessions, 1);
  const BodyFrame after = send(s, 4 * kFrameUs);
  EXPECT_EQ(after.timings.steps, 1);
  EXPECT_GT(after.timings.solve_us, 0);
  for (const auto& p : after.keypoints) EXPECT_TRUE(p.allFinite());
  EXPECT_EQ(s.frames_observed(), 5);
}

TEST_F(SolverTest, BatchesSessionsAndSurvivesLostHands) {
  Session a(*model_, 0, 1), b(*model_, 1.9f, 2);
  for (int i = 0; i < 10; ++i) {
    send(a, i * kFrameUs);
    send(b, i * kFrameUs, kPartHead);  // no hands at all
  }
  Session* batch[] = {&a, &b};
  EXPECT_EQ(tick(*model_, batch, 1, 0).sessions, 2);
  const BodyFrame fb = send(b, 10 * kFrameUs, kPartHead);
  for (const auto& p : fb.keypoints) EXPECT_TRUE(p.allFinite());
  EXPECT_EQ(fb.targets.size(), 1u);
  // A taller user: the model's pose scaled up (the head follows the measured head).
  EXPECT_GT(fb.keypoints[body::kHead].y(), 1.0f);
}

TEST_F(SolverTest, AnActionTakesTheHandsForItsSpanAndTicksWithItsContacts) {
  Session s(*model_, 0, 1);
  for (int i = 0; i < 10; ++i) send(s, i * kFrameUs);
  Session* batch[] = {&s};
  tick(*model_, batch, 1, 0);
  const int palms_a = model_->body().find_site("left_palm");
  const int palms_b = model_->body().find_site("right_palm");
  ASSERT_GE(palms_a, 0);
  ASSERT_GE(palms_b, 0);
  // Clap from 0.5 s to 0.7 s after the newest frame: the hands give way 0.4 s around it.
  const int64_t now = 9 * kFrameUs;
  s.act({{palms_a, palms_b, now + 500'000, now + 700'000}});
  EXPECT_FALSE(s.acting(now));
  EXPECT_TRUE(s.acting(now + 200'000));
  EXPECT_TRUE(s.acting(now + 1'000'000));
  EXPECT_FALSE(s.acting(now + 1'200'000));
  // Inside the span the answer follows the window, not the tracked wrists: head target only.
  const int first = static_cast<int>((now + 200'000) / kFrameUs) + 1;
  BodyFrame during;
  for (int i = 10; i <= first; ++i) during = send(s, i * kFrameUs);
  EXPECT_EQ(during.targets.size(), 1u);
  for (int i = first + 1; i < first + 12; ++i) {
    send(s, i * kFrameUs);
    if (s.due()) {
      EXPECT_EQ(tick(*model_, batch, 2, i * kFrameUs).sessions, 1);
    }
  }
  for (const auto& p : send(s, (first + 12) * kFrameUs).keypoints) EXPECT_TRUE(p.allFinite());
  // After it the hands are tracked again.
  const int after = static_cast<int>((now + 1'300'000) / kFrameUs);
  EXPECT_EQ(send(s, after * kFrameUs).targets.size(), 13u);
  s.act({});
  EXPECT_FALSE(s.acting(now + 600'000));
}

TEST_F(SolverTest, ARecentredHeadReanchorsTheSessionAtItsNewPlace) {
  // OpenXR apps move the reference space (a recentre, a teleport): every tracker jumps 5 m in
  // one frame. The body goes with them at once, is never answered between the two places, and
  // no tick solved before the jump drags it back.
  Session s(*model_, 0, 1);
  Session* batch[] = {&s};
  int i = 0;
  for (; i < 40; ++i) {
    send(s, i * kFrameUs);
    if (s.due()) tick(*model_, batch, 2, i * kFrameUs);
  }
  EXPECT_EQ(s.recentres(), 0);  // standing and reaching is not a jump
  body::Pose moved_pose = test_pose();
  moved_pose.translation += Vector3f(4.0f, 0, -3.0f);
  body::FkFrame moved;
  body::forward_kinematics(model_->body(), moved_pose, &moved);
  int back_after = -1;
  for (int k = 0; k < 30; ++k, ++i) {
    const BodyFrame f =
        s.observe(tracker_input(model_->body(), moved, kVr, i * kFrameUs), i * kFrameUs);
    float error = 0;
    for (int j : {body::kHead, body::kLeftWrist, body::kRightWrist})
      error = std::max(error, (f.keypoints[j] - moved.positions[j]).norm());
    if (error < 0.02f && back_after < 0) back_after = k;
    EXPECT_LT((f.keypoints[body::kPelvis] - moved.positions[body::kPelvis]).norm(), 0.5f)
        << "frame " << k << " after the jump";
    if (s.due()) tick(*model_, batch, 2, i * kFrameUs);
  }
  EXPECT_EQ(s.recentres(), 1);
  EXPECT_EQ(back_after, 0) << "frames until the body is within 2 cm of the trackers";
  // Recentres often come with lost tracking: a few frames without the head, then the head
  // elsewhere, is a jump too.
  for (int k = 0; k < 3; ++k, ++i)
    s.observe(tracker_input(model_->body(), moved, kPartLeftWrist, i * kFrameUs), i * kFrameUs);
  body::Pose back_pose = test_pose();
  body::FkFrame back;
  body::forward_kinematics(model_->body(), back_pose, &back);
  const BodyFrame f =
      s.observe(tracker_input(model_->body(), back, kVr, i * kFrameUs), i * kFrameUs);
  EXPECT_EQ(s.recentres(), 2);
  EXPECT_LT((f.keypoints[body::kHead] - back.positions[body::kHead]).norm(), 0.02f);
}

// StreamParams::carry_moments: the first tick is a fresh Adam's either way; the next ones go on
// from the moments the window's frames brought; a session that joins a carried batch is answered
// (its moments start at zero, which this test does not see).
TEST(SolverMoments, CarriedMomentsChangeTheTicksAfterTheFirst) {
  body::FkFrame truth;
  std::vector<std::vector<Vector3f>> legs[2];
  for (const bool carry : {false, true}) {
    torch::manual_seed(3);
    StreamParams params;
    params.window = 30;
    params.carry_moments = carry;
    // Weights that read the noise, so that the optimiser's steps move the window's legs.
    const StreamModel model(testing::standing_prior(0.1, 0.3), body::BodyModel::default_body(),
                            params);
    body::forward_kinematics(model.body(), test_pose(), &truth);
    Session s(model, 0, 1), joining(model, 0, 2);
    Session* one[] = {&s};
    Session* both[] = {&s, &joining};
    for (int i = 0; i < 16; ++i) {
      const int64_t t = i * kFrameUs;
      const BodyFrame f = s.observe(tracker_input(model.body(), truth, kVr, t), t);
      if (i >= 10) joining.observe(tracker_input(model.body(), truth, kVr, t), t);
      if (i == 1 || i == 4) legs[carry].push_back({f.keypoints[body::kLeftKnee]});
      if (s.due()) tick(model, i >= 10 ? std::span<Session* const>(both) : one, 2, t);
    }
    const BodyFrame f =
        joining.observe(tracker_input(model.body(), truth, kVr, 16 * kFrameUs), 16 * kFrameUs);
    for (const auto& p : f.keypoints) EXPECT_TRUE(p.allFinite());
  }
  // Frame 1 is answered from the first tick's window, frame 4 from the second's.
  ASSERT_EQ(legs[0].size(), 2u);
  ASSERT_EQ(legs[1].size(), 2u);
  EXPECT_TRUE(legs[0][0][0].isApprox(legs[1][0][0]));
  EXPECT_GT((legs[0][1][0] - legs[1][1][0]).norm(), 1e-5f);
}

TEST(SolverMoments, TheTickUsesItsDecayRates) {
  // Adam's first update is the gradient's sign whatever its decay rates; from the second on they
  // weigh it: the same ticks at torch's rates and at adam_beta2 0.5 answer differently.
  body::FkFrame truth;
  std::vector<Vector3f> knees[2];
  for (const int variant : {0, 1}) {
    torch::manual_seed(3);
    StreamParams params;
    params.window = 30;
    if (variant == 1) params.adam_beta2 = 0.5;
    const StreamModel model(testing::standing_prior(0.1, 0.3), body::BodyModel::default_body(),
                            params);
    body::forward_kinematics(model.body(), test_pose(), &truth);
    Session s(model, 0, 1);
    Session* one[] = {&s};
    for (int i = 0; i < 8; ++i) {
      const int64_t t = i * kFrameUs;
      const BodyFrame f = s.observe(tracker_input(model.body(), truth, kVr, t), t);
      knees[variant].push_back(f.keypoints[body::kLeftKnee]);
      if (s.due()) tick(model, one, 2, t);
    }
  }
  float most = 0;
  for (size_t i = 0; i < knees[0].size(); ++i)
    most = std::max(most, (knees[0][i] - knees[1][i]).norm());
  EXPECT_GT(most, 1e-5f);
}

// A session of the untrained standing prior with these settings, after six frames of the
// tracked body standing still, ticking when due: its first windows, its feet planted.
struct StandingSession {
  StandingSession(const StreamParams& params, const body::FkFrame& truth)
      : model(testing::standing_prior(0.1), body::BodyModel::default_body(), params),
        session(model, 0, 1) {
    Session* batch[] = {&session};
    for (; next < 6; ++next) {
      session.observe(tracker_input(model.body(), truth, kVr, next * kFrameUs), next * kFrameUs);
      if (session.due()) tick(model, batch, 2, next * kFrameUs);
    }
  }
  // The tracked body at time t_us, answered.
  BodyFrame send(const body::FkFrame& truth, int64_t t_us) {
    return session.observe(tracker_input(model.body(), truth, kVr, t_us), t_us);
  }
  StreamModel model;
  Session session;
  int next = 0;  // the next frame's index
};

TEST_F(SolverTest, PlantedFeetStayWhereTheyStoodWhileTheBodySlides) {
  // Between ticks the correction slides the body under the moving head; feet on the floor stay
  // where they stood (foot_lock), creep after the window's feet no faster than foot_follow_mps,
  // or slide with the body (without the lock).
  enum class Feet { kLocked, kFollowing, kFree };
  for (const Feet feet : {Feet::kLocked, Feet::kFollowing, Feet::kFree}) {
    StreamParams params = model_->params();
    params.foot_lock = feet != Feet::kFree;
    params.foot_follow_mps = feet == Feet::kFollowing ? 0.1 : 0.0;
    StandingSession standing(params, truth_);
    const int i = standing.next;
    const BodyFrame first = standing.send(truth_, i * kFrameUs);
    float drift = 0;
    for (int k = 1; k <= 8; ++k) {  // the head leans 8 cm forward over 8 frames, no tick
      body::FkFrame moved = truth_;
      for (auto& p : moved.positions) p.z() += 0.01f * static_cast<float>(k);
      const int64_t t = (i + k) * kFrameUs;
      const BodyFrame f = standing.send(moved, t);
      EXPECT_LT((f.keypoints[body::kHead] - moved.positions[body::kHead]).norm(), 0.01f);
      for (int ankle : {body::kLeftAnkle, body::kRightAnkle})
        drift = std::max(drift, (f.keypoints[ankle] - first.keypoints[ankle]).norm());
    }
    if (feet == Feet::kLocked) {
      // Straight legs cannot quite follow an 8 cm lean: the ankle lifts by the leg's few
      // millimetres of shortfall, and no more.
      EXPECT_LT(drift, 0.01f) << "planted ankles moved";
    } else if (feet == Feet::kFollowing) {
      // 8 frames at 0.1 m/s: 2.7 cm toward the window's feet, which went 8 cm with the body.
      EXPECT_GT(drift, 0.015f) << "planted ankles did not follow the window's";
      EXPECT_LT(drift, 0.027f + 0.01f) << "planted ankles followed faster than foot_follow_mps";
    } else {
      EXPECT_GT(drift, 0.07f) << "without the lock the feet go with the body";
    }
  }
}

TEST_F(SolverTest, APlantedFootStandsAtTheFloorHeight) {
  // The default body stands with its toe joints 2 cm up; a floor of 3.5 cm plants them there,
  // the knees bent to hold them, the head still where it is tracked. Without one they stay.
  // (A floor under the toes brings them down only as far as the leg reaches, and this prior's
  // legs are straight: the validation sweeps measure that half, README "Steps over the floor".)
  std::map<double, float> toe_of;
  for (const double floor_m : {0.0, 0.035}) {
    StreamParams params = model_->params();
    params.foot_floor_m = floor_m;
    StandingSession standing(params, truth_);
    const BodyFrame f = standing.send(truth_, standing.next * kFrameUs);
    EXPECT_LT((f.keypoints[body::kHead] - truth_.positions[body::kHead]).norm(), 0.01f);
    toe_of[floor_m] = std::min(f.keypoints[body::kLeftFoot].y(), f.keypoints[body::kRightFoot].y());
  }
  EXPECT_LT(toe_of[0.0], 0.03f) << "the toes stood higher than the body's own";
  EXPECT_GT(toe_of[0.035], 0.035f - 0.002f) << "a toe planted under the floor height";
  EXPECT_LT(toe_of[0.035], 0.035f + 0.005f) << "the toes were lifted further than the floor";
}

TEST_F(SolverTest, AFootLeftBehindStepsAfterTheBodyInsteadOfSliding) {
  // The head walks on at 0.6 m/s with no tick, so the window's legs go with the body and a
  // planted foot falls behind until it is out of reach. Released, it goes to the window's foot
  // by a step that lifts its toe foot_step_m (the default, or 0.1 m) above the floor height
  // (the window's toes stand lower, at the body's own 2 cm), or slides there along the floor as
  // the leg's joints are blended (0), which lifts it only by the swing of the blend.
  // A step swings only once lifted and comes down where its landing began: at 30, 72, 90 and
  // 120 Hz its toe never moves along the floor (below the skating metric's 5 cm, faster than
  // its 0.5 m/s, motion::skating_ratio).
  const double shipped = model_->params().foot_step_m;
  for (const int64_t frame_us :
       {kFrameUs, int64_t{13'889}, kFrameUs / 3, int64_t{8'333}}) {  // 30, 72, 90, 120 Hz
    std::map<double, float> rise_of, top_of;
    std::map<double, int> skating_of;
    for (const double step_m : {shipped, 0.1, 0.0}) {
      SCOPED_TRACE(::testing::Message()
                   << "foot_step_m " << step_m << ", frames of " << frame_us << " us");
      StreamParams params = model_->params();
      params.foot_step_m = step_m;
      params.foot_follow_mps = 0;
      params.smoothing.enabled = false;
      StandingSession standing(params, truth_);
      const int64_t start = standing.next * kFrameUs;
      const int ankle = body::kLeftAnkle;
      const BodyFrame first = standing.send(truth_, start);
      ASSERT_LT(first.keypoints[body::kLeftFoot].y(), 0.05f) << "the toe starts off the floor";
      float rise = 0, top = 0, travelled = 0, biggest_move = 0;
      Vector3f last = first.keypoints[ankle], last_toe = first.keypoints[body::kLeftFoot];
      int skating = 0;
      const auto frames = static_cast<int>(1'000'000 / frame_us);  // a second
      for (int k = 1; k <= frames; ++k) {
        const int64_t t = start + k * frame_us;
        body::FkFrame moved = truth_;
        for (auto& p : moved.positions) p.z() += 0.6f * static_cast<float>(t - start) * 1e-6f;
        const BodyFrame f = standing.send(moved, t);
        const Vector3f a = f.keypoints[ankle];
        rise = std::max(rise, a.y() - first.keypoints[ankle].y());
        travelled = a.z() - first.keypoints[ankle].z();
        biggest_move = std::max(biggest_move, (a - last).norm());
        last = a;
        const Vector3f toe = f.keypoints[body::kLeftFoot];
        top = std::max(top, toe.y());
        const float slid = Eigen::Vector2f(toe.x() - last_toe.x(), toe.z() - last_toe.z()).norm();
        if (toe.y() < 0.05f && last_toe.y() < 0.05f && slid > 0.5f * frame_us * 1e-6f) ++skating;
        last_toe = toe;
      }
      skating_of[step_m] = skating;
      EXPECT_GT(travelled, 0.3f) << "the foot stayed behind";
      EXPECT_LT(biggest_move, 0.2f) << "the foot jumped";
      rise_of[step_m] = rise;
      top_of[step_m] = top;
    }
    SCOPED_TRACE(::testing::Message() << "frames of " << frame_us << " us");
    // The ankle rises with the toe (the foot keeps its turn here).
    EXPECT_GT(rise_of[0.1], rise_of[0.0] + 0.025f) << "the released foot did not step";
    EXPECT_LT(rise_of[0.1], 0.1f + 0.01f) << "it lifted higher than foot_step_m";
    const auto floor_m = static_cast<float>(model_->params().foot_floor_m);
    EXPECT_GT(top_of[shipped], floor_m + static_cast<float>(shipped) - 0.005f)
        << "the toe cleared less than foot_step_m over the floor height";
    EXPECT_EQ(skating_of[shipped], 0) << "frames the stepping toe moved along the floor";
    EXPECT_EQ(skating_of[0.1], 0) << "frames the stepping toe moved along the floor";
    EXPECT_GT(skating_of[0.0], 0) << "the blended leg's foot did not slide (the check is blind)";
  }
}

TEST_F(SolverTest, AWindowIsMovedAlongTheFloorToMeetTheHead) {
  // The head walks 1 m along +x over the window; the untrained prior answers every window with
  // a body standing at its canonical origin, where the first frame was. Aligned, the window's
  // head meets the tracked head on average; not aligned, it stays half a metre behind.
  StreamParams params = model_->params();
  params.speed_fit = 0;  // the alignment alone
  for (const bool align : {true, false}) {
    params.align_window = align;
    const StreamModel model(testing::standing_prior(0.1), body::BodyModel::default_body(), params);
    Session s(model, 0, 1);
    Vector3f mean_head = Vector3f::Zero();
    const int n = params.window;
    for (int i = 0; i < n; ++i) {
      body::FkFrame moved = truth_;
      for (Vector3f& p : moved.positions) p.x() += static_cast<float>(i) / (n - 1);
      s.observe(tracker_input(model.body(), moved, kVr, i * kFrameUs), i * kFrameUs);
      mean_head += moved.positions[body::kHead] / static_cast<float>(n);
    }
    Session* batch[] = {&s};
    ASSERT_EQ(tick(model, batch, 1, 0).sessions, 1);
    int64_t end = 0;
    const auto window = s.window_keypoints(&end);
    ASSERT_EQ(window.size(), static_cast<size_t>(n));
    Vector3f window_head = Vector3f::Zero();
    for (const auto& k : window) window_head += k[body::kHead] / static_cast<float>(n);
    const float miss =
        Eigen::Vector2f(window_head.x() - mean_head.x(), window_head.z() - mean_head.z()).norm();
    if (align)
      EXPECT_LT(miss, 0.01f);
    else
      EXPECT_GT(miss, 0.3f);
  }
}

TEST_F(SolverTest, TheTrackedFingertipsWeighInTheWindowAsTheirWeightSays) {
  // A prior with random weights, so that the optimised noise moves the window. At weight 0 the
  // window is the one solved for a session that tracks no fingertips; at 1 they pull it.
  auto solved = [&](double weight, uint32_t parts) {
    StreamParams params = model_->params();
    params.fingertip_weight = weight;
    const StreamModel model(testing::standing_prior(0.1, 0.5), body::BodyModel::default_body(),
                            params);
    Session s(model, 0, 7);
    for (int i = 0; i < params.window; ++i)
      s.observe(tracker_input(model.body(), truth_, parts, i * kFrameUs), i * kFrameUs);
    Session* batch[] = {&s};
    EXPECT_EQ(tick(model, batch, 3, 0).sessions, 1);
    int64_t end = 0;
    return s.window_keypoints(&end);
  };
  constexpr uint32_t kNoTips = kPartHead | kPartLeftWrist | kPartRightWrist;
  const auto none = solved(1.0, kNoTips), zero = solved(0.0, kVr), one = solved(1.0, kVr);
  ASSERT_EQ(none.size(), one.size());
  float zero_moved = 0, one_moved = 0;
  for (size_t i = 0; i < none.size(); ++i)
    for (int j = 0; j < body::kNumJoints; ++j) {
      zero_moved = std::max(zero_moved, (zero[i][j] - none[i][j]).norm());
      one_moved = std::max(one_moved, (one[i][j] - none[i][j]).norm());
    }
  EXPECT_LT(zero_moved, 1e-5f);
  EXPECT_GT(one_moved, 1e-3f);
}

TEST_F(SolverTest, AWindowIsGivenTheTrackedSpeedWhenTheHeadTravels) {
  // The head goes `metres` along +x over the window, and the untrained prior answers with a body
  // standing still. Aligned alone, the window's head is where the tracked head is on average
  // and off at the window's ends; with the speed fit, it is with the head on every frame. Half
  // the fit closes half the miss. A head that hardly travels (a person leaning) is left alone.
  const auto worst_miss = [&](float metres, double fit) {
    StreamParams params = model_->params();
    params.align_window = true;
    params.speed_fit = fit;
    params.speed_fit_min_mps = 0.25;
    const StreamModel model(testing::standing_prior(0.1), body::BodyModel::default_body(), params);
    Session s(model, 0, 1);
    const int n = params.window;
    std::vector<Vector3f> heads;
    for (int i = 0; i < n; ++i) {
      body::FkFrame moved = truth_;
      for (Vector3f& p : moved.positions) p.x() += metres * static_cast<float>(i) / (n - 1);
      s.observe(tracker_input(model.body(), moved, kVr, i * kFrameUs), i * kFrameUs);
      heads.push_back(moved.positions[body::kHead]);
    }
    Session* batch[] = {&s};
    EXPECT_EQ(tick(model, batch, 1, 0).sessions, 1);
    int64_t end = 0;
    const auto window = s.window_keypoints(&end);
    EXPECT_EQ(window.size(), static_cast<size_t>(n));
    float worst = 0;
    for (size_t i = 0; i < window.size(); ++i) {
      const Vector3f d = window[i][body::kHead] - heads[i];
      worst = std::max(worst, Eigen::Vector2f(d.x(), d.z()).norm());
    }
    return worst;
  };
  // 1 m over the window's 30 frames (about 1 m/s): a walk.
  const float unfitted = worst_miss(1.0f, 0.0);
  EXPECT_GT(unfitted, 0.4f) << "without the fit the window's ends should miss";
  EXPECT_LT(worst_miss(1.0f, 1.0), 0.03f) << "the fitted window did not take the head's speed";
  EXPECT_NEAR(worst_miss(1.0f, 0.5), unfitted / 2, 0.03f);
  // 15 cm over the window (about 0.15 m/s): a lean, under speed_fit_min_mps.
  const float leaning = worst_miss(0.15f, 0.0);
  EXPECT_GT(leaning, 0.05f);
  EXPECT_NEAR(worst_miss(0.15f, 1.0), leaning, 1e-4f) << "a leaning head moved the window";
}

// A head at the given height, upright, and wrists `span` apart, at time t.
Observation seen_at(int64_t t_us, float head_y, float span = 0.5f) {
  Observation o;
  o.time_us = t_us;
  o.parts = kPartHead | kPartLeftWrist | kPartRightWrist;
  o.head = Vector3f(0.1f, head_y, 0.2f);
  o.wrist[0] = Vector3f(0.1f + span / 2, 1.0f, 0.3f);
  o.wrist[1] = Vector3f(0.1f - span / 2, 1.0f, 0.3f);
  return o;
}

TEST(Calibration, TheStandingHeadGivesTheHeightWithinSecondsAndNeverJumps) {
  const float standing_head = 1.45f, span = 1.4f, height = 1.6f;
  for (const float scale : {0.9f, 1.0f, 1.15f}) {
    HeightEstimator e({}, standing_head, span, Vector3f::Zero(), height);
    EXPECT_FLOAT_EQ(e.scale(), 1.0f);  // nothing seen yet
    // A walk: the head bobs up to 4 cm under standing height, 90 Hz; a crouch from 2 to 3 s,
    // a look at the floor from 3 to 3.5 s, and one frame of a lost head 2 m up at 4 s.
    float last = 0, largest_step = 0;
    for (int i = 0; i < 90 * 8; ++i) {
      const double t = i / 90.0;
      float y = scale * standing_head - 0.04f * static_cast<float>(std::abs(std::sin(6 * t)));
      if (t >= 2 && t < 3) y -= 0.5f;
      Observation o = seen_at(static_cast<int64_t>(t * 1e6), y);
      if (t >= 3 && t < 3.5) o.head_rotation = axis_angle_to_matrix<float>(Vector3f(1.2f, 0, 0));
      if (i == 360) o.head.y() = 2 + y;
      e.observe(o);
      if (i > 0) largest_step = std::max(largest_step, std::abs(e.height_m() - last));
      last = e.height_m();
      if (t >= 5) {
        EXPECT_NEAR(e.height_m() / (scale * height), 1.0f, 0.03f) << scale << " " << t;
      }
    }
    // Under 1.5 cm a frame while settling, nothing like the 2 m glitch or the 50 cm crouch.
    EXPECT_LT(largest_step, 0.015f) << scale;
  }
}

TEST(Calibration, StretchedArmsBoundTheHeightFromBelow) {
  // A user who starts crouched (the head 40 cm low) with the arms out: the span says how big
  // the body is.
  HeightEstimator e({}, 1.45f, 1.4f, Vector3f::Zero(), 1.6f);
  for (int i = 0; i < 90 * 2; ++i) e.observe(seen_at(i * 11'111, 1.1f * 1.45f - 0.4f, 1.1f * 1.4f));
  EXPECT_NEAR(e.scale(), 1.1f, 0.01f);
}

TEST_F(SolverTest, ABodyForTheDisplayTimeIsWhereTheTrackersWillBe) {
  // The whole body walking along x at 1 m/s; the app shows each answer 40 ms after its frame.
  Session now(*model_, 1.0f * model_->body().height_m(), 1),
      ahead(*model_, 1.0f * model_->body().height_m(), 2);
  BodyFrame a, b;
  body::FkFrame moved = truth_;
  for (int i = 0; i < 90; ++i) {
    const int64_t t = i * 11'111;
    for (int k = 0; k < body::kNumKeypoints; ++k)
      moved.positions[k] = truth_.positions[k] + Vector3f(1e-6f * t, 0, 0);
    TrackerInput in = tracker_input(model_->body(), moved, kVr, t);
    a = now.observe(in, t);
    in.display_time_us = t + 40'000;
    b = ahead.observe(in, t);
  }
  EXPECT_EQ(a.display_time_us, a.time_us);
  EXPECT_EQ(b.display_time_us, b.time_us + 40'000);
  // Where the head and wrists will be: 4 cm on for the current answer, within 2 mm for the
  // predicted one.
  for (int k : {body::kHead, body::kLeftWrist, body::kRightWrist}) {
    const Vector3f then = moved.positions[k] + Vector3f(0.04f, 0, 0);
    EXPECT_NEAR((a.keypoints[k] - then).norm(), 0.04f, 0.005f) << k;
    EXPECT_LT((b.keypoints[k] - then).norm(), 0.002f) << k;
  }
}

TEST_F(SolverTest, AHeadCarriedToTheDisplayTimeDoesNotAmplifyTheTrackingsNoise) {
  // A head standing still, tracked with 5 mm of noise that changes sign each 90 Hz frame; each
  // answer shown 40 ms on. A velocity over the last model frame alone (33 ms, three frames back:
  // the other sign) would carry the noise on 1.2 times more, to 3.4 times its size.
  Session s(*model_, 1.0f * model_->body().height_m(), 1);
  double squared = 0;
  int count = 0;
  for (int i = 0; i < 180; ++i) {
    const int64_t t = i * 11'111;
    body::FkFrame seen = truth_;
    const float noise = (i % 2 == 0 ? 1 : -1) * 0.005f;
    for (auto& p : seen.positions) p.x() += noise;
    TrackerInput in = tracker_input(model_->body(), seen, kVr, t);
    in.display_time_us = t + 40'000;
    const BodyFrame b = s.observe(in, t);
    if (i < 90) continue;
    squared += (b.keypoints[body::kHead] - truth_.positions[body::kHead]).squaredNorm();
    ++count;
  }
  EXPECT_LT(std::sqrt(squared / count), 1.5 * 0.005);
}

TEST_F(SolverTest, AnswersAreOnTheUsersOwnBody) {
  // A user's body 1.1 times the default one: the window is the prior's body's, the answers the
  // user's, at its height, with its keypoints.
  std::array<Vector3f, body::kNumKeypoints> rest = body::default_rest_positions();
  for (Vector3f& p : rest) p *= 1.1f;
  const auto own = std::make_shared<const body::BodyModel>(rest);
  StreamParams params;
  params.window = 30;
  const StreamModel model(testing::standing_prior(0.1), body::BodyModel::default_body(), params,
                          own);
  ASSERT_TRUE(model.own_body());
  Session s(model, 0, 1);
  EXPECT_FALSE(s.height_estimated());
  EXPECT_FLOAT_EQ(s.body_height_m(), own->height_m());
  body::FkFrame user;
  body::forward_kinematics(*own, test_pose(), &user);
  BodyFrame b;
  for (int i = 0; i < 12; ++i) {
    const int64_t t = i * kFrameUs;
    b = s.observe(tracker_input(*own, user, kVr, t), t);
    if (s.due()) {
      Session* batch[] = {&s};
      tick(model, batch, 1, t);
    }
  }
  body::FkFrame fk;
  body::forward_kinematics(*own, b.pose, &fk);
  for (int k = 0; k < body::kNumKeypoints; ++k)
    EXPECT_LT((fk.positions[k] - b.keypoints[k]).norm(), 1e-4f) << k;
  for (int k : {body::kHead, body::kLeftWrist, body::kRightWrist})
    EXPECT_LT((b.keypoints[k] - user.positions[k]).norm(), 0.01f) << k;
}

TEST_F(SolverTest, ASessionWithoutAHeightFindsThePersonsSize) {
  // A person 1.2 times the default body, standing: no height at SessionOpen. This person stands
  // on the default body's own foot sites, toe joints 2 cm up, not at the captures' 4.3 cm
  // (StreamParams::foot_floor_m): no floor, so that the feet show the size alone.
  StreamParams params = model_->params();
  params.foot_floor_m = 0;
  const StreamModel model(testing::standing_prior(0.1), body::BodyModel::default_body(), params);
  Session estimated(model, 0, 1), told(model, 1.9f, 2);
  EXPECT_TRUE(estimated.height_estimated());
  EXPECT_FALSE(told.height_estimated());
  EXPECT_FLOAT_EQ(told.body_height_m(), 1.9f);
  const float truth = 1.2f * model.body().height_m();
  BodyFrame last;
  for (int i = 0; i < 30 * 6; ++i) {
    const int64_t t = i * kFrameUs;
    last = estimated.observe(tracker_input(model.body(), truth_, kVr, t, 1.2f), t);
    told.observe(tracker_input(model.body(), truth_, kVr, t, 1.2f), t);
    if (estimated.due()) {
      Session* batch[] = {&estimated, &told};
      tick(model, batch, 1, t);
    }
  }
  EXPECT_NEAR(estimated.body_height_m() / truth, 1.0f, 0.03f);
  EXPECT_FLOAT_EQ(last.body_height_m, estimated.body_height_m());
  EXPECT_FLOAT_EQ(told.body_height_m(), 1.9f);
  // At its size the body stands on the floor: its lowest point within 2 cm of the truth's.
  float lowest = 1e9f, truth_lowest = 1e9f;
  for (int k = 0; k < body::kNumJoints; ++k) {
    lowest = std::min(lowest, last.keypoints[k].y());
    truth_lowest = std::min(truth_lowest, 1.2f * truth_.positions[k].y());
  }
  EXPECT_NEAR(lowest, truth_lowest, 0.02f);
}

TEST(StreamModelTest, StandsInThePriorsMeanPose) {
  // A prior whose data, on average, bends the left knee: the standing pose bends it alike, and
  // stands at the mean's pelvis height, facing +z.
  diffusion::Prior prior = testing::standing_prior(0.1);
  const Matrix3f knee = axis_angle_to_matrix<float>(Vector3f(0.4f, 0, 0));
  const int at = motion::kLocalRotations + (body::kLeftKnee - 1) * 6;
  prior.mean.narrow(0, at, 6).copy_(matrix_to_rotation_6d(
      torch::from_blob(const_cast<float*>(knee.data()), {3, 3}).t().contiguous()));
  const float height = prior.mean[motion::kJointPositions + 1].item<float>();
  const StreamModel model(std::move(prior), body::BodyModel::default_body(), {});
  const body::Pose& standing = model.standing();
  EXPECT_LT(rotation_error(axis_angle_to_matrix<float>(standing.axis_angle[body::kLeftKnee]), knee),
            1e-4f);
  EXPECT_LT(standing.axis_angle[0].norm(), 1e-4f);
  body::FkFrame fk;
  body::forward_kinematics(model.body(), standing, &fk);
  EXPECT_NEAR(fk.positions[body::kPelvis].y(), height, 1e-4f);
  EXPECT_NEAR(fk.positions[body::kPelvis].x(), 0, 1e-5f);
}

TEST(CarryWindow, ShiftsThePastAndCarriesTheLastPoseUnderTheHead) {
  // The warm start of a tick: the last window's frames move back by the shift, exactly; the
  // new frames hold its last pose, under the observed head where there is one and at the last
  // root velocity where not.
  torch::manual_seed(8);
  const int64_t n = 10, shift = 3;
  const at::Tensor translation = torch::randn({n, 3});
  const at::Tensor rotations = axis_angle_to_matrix(torch::randn({n, body::kNumJoints, 3}) * 0.3);
  std::vector<Observation> newest(shift);
  newest[0].parts = kPartHead;
  newest[0].head = Vector3f(2.0f, 1.7f, -1.0f);
  newest[2].parts = kPartHead | kPartLeftWrist;
  newest[2].head = Vector3f(2.5f, 1.6f, -1.2f);
  const Vector3f head_over_root(0.1f, 0.6f, 0.05f);
  at::Tensor tr, rot;
  carry_window(translation, rotations, newest, head_over_root, &tr, &rot);
  ASSERT_EQ(tr.sizes(), translation.sizes());
  ASSERT_EQ(rot.sizes(), rotations.sizes());
  EXPECT_TRUE(torch::equal(tr.narrow(0, 0, n - shift), translation.narrow(0, shift, n - shift)));
  EXPECT_TRUE(torch::equal(rot.narrow(0, 0, n - shift), rotations.narrow(0, shift, n - shift)));
  for (int64_t i = n - shift; i < n; ++i) EXPECT_TRUE(torch::equal(rot[i], rotations[n - 1]));
  const at::Tensor velocity = translation[n - 1] - translation[n - 2];
  for (int64_t i = 0; i < shift; ++i) {
    const at::Tensor at_velocity = translation[n - 1] + (i + 1) * velocity;
    const at::Tensor got = tr[n - shift + i];
    // The height always follows the velocity; x and z the head when it was seen.
    EXPECT_NEAR(got[1].item<float>(), at_velocity[1].item<float>(), 1e-5f);
    if (newest[i].parts & kPartHead) {
      EXPECT_NEAR(got[0].item<float>(), newest[i].head.x() - head_over_root.x(), 1e-5f);
      EXPECT_NEAR(got[2].item<float>(), newest[i].head.z() - head_over_root.z(), 1e-5f);
    } else {
      EXPECT_TRUE(torch::allclose(got, at_velocity, 1e-5, 1e-5)) << "frame " << i;
    }
  }
}

TEST_F(SolverTest, FramesAreAnsweredFromTheWindowAtTheirOwnTime) {
  // The window reaches lookahead_frames past the newest observation; a frame is answered from
  // the window's motion at its own time, so between ticks the legs keep moving as the window
  // says (the correction slides the body and bends the arms, and leaves the legs' shape alone).
  StreamParams params = model_->params();
  params.lookahead_frames = 6;
  params.foot_lock = false;          // the legs' shape is the window's here,
  params.smoothing.enabled = false;  // unfiltered
  // Random weights, so the window's legs differ from frame to frame.
  const StreamModel ahead_model(testing::standing_prior(0.1, 0.3), body::BodyModel::default_body(),
                                params);
  Session s(ahead_model, 0, 1);
  for (int i = 0; i < 4; ++i) send(s, i * kFrameUs);
  Session* batch[] = {&s};
  ASSERT_EQ(tick(ahead_model, batch, 1, 0).sessions, 1);
  int64_t end = 0;
  const auto window = s.window_keypoints(&end);
  const int ahead = params.lookahead_frames;
  EXPECT_EQ(end, (3 + ahead) * kFrameUs);
  auto shin = [](const auto& k) { return Vector3f(k[body::kLeftAnkle] - k[body::kLeftKnee]); };
  for (int f : {3, 5}) {  // the newest observed frame, and two frames into the look-ahead
    const BodyFrame answer = send(s, f * kFrameUs, kPartHead);
    const auto& frame = window[window.size() - 1 - (3 + ahead - f)];
    EXPECT_LT((shin(answer.keypoints) - shin(frame)).norm(), 1e-4f) << "frame " << f;
  }
}

TEST(StepController, FewerStepsWhenTicksOverrunMoreWhenFast) {
  StreamParams p;
  p.min_steps = 1;
  p.max_steps = 8;
  StepController c(p);  // budget: 3 frames x 0.8 = 80 ms
  EXPECT_EQ(c.steps(), 8);
  c.record(150'000);  // nearly twice the budget: about half the steps
  EXPECT_EQ(c.steps(), 4);
  c.record(85'000);  // just over: one fewer
  EXPECT_EQ(c.steps(), 3);
  c.record(500'000);
  EXPECT_EQ(c.steps(), 1);
  c.record(500'000);
  EXPECT_EQ(c.steps(), 1);  // never below min_steps
  c.record(1'000);
  EXPECT_EQ(c.steps(), 2);
}

}  // namespace
}  // namespace fusion::stream
