#include "stream/solver.h"

#include <ATen/CPUGeneratorImpl.h>
#include <torch/torch.h>

#include <algorithm>
#include <chrono>

#include "body/skeleton.h"
#include "core/clock.h"
#include "core/rotation.h"
#include "core/rotation_torch.h"
#include "diffusion/schedule.h"
#include "dno/objectives.h"
#include "dno/optimizer.h"
#include "motion/features.h"

namespace fusion::stream {
namespace {

using Eigen::Matrix3f;
using Eigen::Vector3f;

constexpr double kFastestPerson = 10;      // m/s: a head faster than this was moved by the app
constexpr int64_t kHeadSpeedUs = 100'000;  // the span the head's speed is taken over
constexpr float kFootTurn = 0.7f;          // or turned this far (radians) from the window's foot
// A step lifts over its first kStepLift of foot_release_s and comes down over its last kStepLand.
constexpr float kStepLift = 0.15f;
constexpr float kStepLand = 0.15f;
constexpr double kStepSlackS = 1e-3;

float smoothstep(float x) {
  x = std::clamp(x, 0.0f, 1.0f);
  return x * x * (3 - 2 * x);
}

// The tracked points the window is pulled towards, in this order.
constexpr int kTracked[kNumTracked] = {
    body::kHead,          body::kLeftWrist,     body::kRightWrist,     body::kLeftThumbTip,
    body::kLeftIndexTip,  body::kLeftMiddleTip, body::kLeftRingTip,    body::kLeftPinkyTip,
    body::kRightThumbTip, body::kRightIndexTip, body::kRightMiddleTip, body::kRightRingTip,
    body::kRightPinkyTip};
constexpr int kOriented[3] = {body::kHead, body::kLeftWrist, body::kRightWrist};

// Which parts hold each tracked point and oriented keypoint.
uint32_t tracked_part(int i) {
  if (i == 0) return kPartHead;
  if (i < 3) return wrist_part(i - 1);
  return fingertip_part(i - 3 < 5 ? 0 : 1);
}

Vector3f tracked_position(const Observation& o, int i) {
  if (i == 0) return o.head;
  if (i < 3) return o.wrist[i - 1];
  return o.fingertips[i - 3];
}

// A ground point and heading for a window with no history: under the head (or a wrist).
bool anchor(const Observation& o, Vector3f* origin, float* yaw) {
  if (o.parts & kPartHead) {
    *origin = Vector3f(o.head.x(), 0, o.head.z());
    *yaw = heading_angle<float>(o.head_rotation);
    return true;
  }
  for (int side = 0; side < 2; ++side) {
    if (o.parts & wrist_part(side)) {
      *origin = Vector3f(o.wrist[side].x(), 0, o.wrist[side].z());
      *yaw = 0;
      return true;
    }
  }
  return false;
}

// The model's standing pose under the observation's head (or a wrist), facing its heading.
body::Pose standing_under(const StreamModel& model, const Observation& o) {
  body::Pose pose = model.standing();
  Vector3f origin(0, 0, 0);
  float yaw = 0;
  anchor(o, &origin, &yaw);
  const Matrix3f tilt = axis_angle_to_matrix<float>(pose.axis_angle[0]);
  pose.axis_angle[0] = matrix_to_axis_angle<float>(Matrix3f(yaw_matrix<float>(yaw) * tilt));
  pose.translation += Vector3f(origin.x(), 0, origin.z());
  return pose;
}

// A world motion (N frames) as the prior sees it: encoded in its own canonical frame and
// normalised, (N, D). Returns the canonical frame through yaw and origin.
at::Tensor encoded_motion(const StreamModel& model, const at::Tensor& translation,
                          const at::Tensor& rotations, float* yaw, Vector3f* origin) {
  const motion::Encoded e = motion::encode(model.torch_body(), {translation, rotations});
  *yaw = e.canonicalization.yaw.item<float>();
  const at::Tensor o = e.canonicalization.origin.contiguous();
  *origin = Vector3f(o[0].item<float>(), o[1].item<float>(), o[2].item<float>());
  return (e.features - model.prior().mean) / model.prior().std;
}

// The prior does not see where on the floor a window stands, nor which way it faces: a window
// moved along the floor or turned about the vertical is as likely as it was. So the tracked
// head's miss along those symmetries is taken out in closed form after each tick, an exact
// minimum of the head's tracking term over them that the tick's few optimiser steps would never
// reach, and that carrying the window from tick to tick would otherwise integrate (each tick's
// canonical frame is its first carried frame, where the prior last put it). The window moves by
// the head's mean miss over the frames it was seen in, and turns by a 2D Procrustes fit about
// that mean once the head's path spreads far enough for a direction to mean something (RMS
// about 9 cm). features (B, N, D) canonical; targets (B, N, 13, 3) and mask (B, N, 13) as the
// tick's; yaws (B,) and origins (B, 3) the canonical frames, updated.
void align_to_head(const StreamModel& model, const at::Tensor& features, const at::Tensor& targets,
                   const at::Tensor& mask, at::Tensor* yaws, at::Tensor* origins) {
  const motion::Decoded canonical = motion::decode_canonical(model.torch_body(), features);
  const at::Tensor head = canonical.fk.positions.select(2, body::kHead);  // (B, N, 3)
  const at::Tensor target = targets.select(2, 0);                         // (B, N, 3)
  const at::Tensor seen = mask.select(2, 0).unsqueeze(-1);                // (B, N, 1)
  const at::Tensor count = seen.sum(1).clamp_min(1);                      // (B, 1)
  at::Tensor head_mean = (head * seen).sum(1) / count;                    // (B, 3)
  at::Tensor target_mean = (target * seen).sum(1) / count;
  head_mean.select(1, 1).zero_();
  target_mean.select(1, 1).zero_();
  const at::Tensor a = (head - head_mean.unsqueeze(1)) * seen;
  const at::Tensor b = (target - target_mean.unsqueeze(1)) * seen;
  const at::Tensor ax = a.select(2, 0), az = a.select(2, 2), bx = b.select(2, 0),
                   bz = b.select(2, 2);
  const at::Tensor sine = (az * bx - ax * bz).sum(1), cosine = (ax * bx + az * bz).sum(1);
  const at::Tensor spread =
      (ax * ax + az * az).sum(1).sqrt() * (bx * bx + bz * bz).sum(1).sqrt();  // m^2
  const at::Tensor theta = at::where(spread > 1.0, at::atan2(sine, cosine), at::zeros_like(sine));
  // Canonical x goes to R(yaw) (R(theta) (x - head_mean) + target_mean) + origin.
  const at::Tensor shift =
      at::matmul(yaw_matrix(*yaws),
                 target_mean.unsqueeze(-1) - at::matmul(yaw_matrix(theta), head_mean.unsqueeze(-1)))
          .squeeze(-1);
  *origins = *origins + shift;
  *yaws = *yaws + theta;
}

// A few steps a tick move a window's speed slowly: on a run the solved window's head path comes
// out shorter than the tracked one, its middle near the head and its ends half a metre off
// (README, "A window at the tracked speed"). So after the alignment the head's horizontal miss
// over the frames it was seen in is fitted by least squares as an offset plus a velocity in the
// frame index, and `weight` of that line is added to the window's root (and its keypoints). A
// speed is not a symmetry of the prior the way a place is: what this moves is the next tick's
// warm start, which then starts at the tracked speed; the answers hardly feel it directly, since
// correct() slides every answered body under the head. The first ticks of a session fit the few
// frames seen so far: a centimetre of tracker jitter over three frames is about 0.15 m/s, under
// the gate. world: the
// decoded window (B, N); targets (B, N, 13, 3) and mask (B, N, 13) as the tick's, in the tick's own
// canonical frame (yaws, origins: before the alignment moved it).
void fit_speed(const at::Tensor& targets, const at::Tensor& mask, const at::Tensor& yaws,
               const at::Tensor& origins, double weight, double min_mps, motion::Decoded* world) {
  const at::Tensor target =
      at::matmul(yaw_matrix(yaws).unsqueeze(1), targets.select(2, 0).unsqueeze(-1)).squeeze(-1) +
      origins.unsqueeze(1);                                            // (B, N, 3) world
  const at::Tensor head = world->fk.positions.select(2, body::kHead);  // (B, N, 3)
  const at::Tensor seen = mask.select(2, 0).unsqueeze(-1);             // (B, N, 1)
  const int64_t n = head.size(1);
  const at::Tensor count = seen.sum(1, true).clamp_min(1);
  const at::Tensor frame = at::arange(n, head.options()).view({1, n, 1});
  const at::Tensor centred = frame - (frame * seen).sum(1, true) / count;  // about the seen mean
  at::Tensor miss = (target - head) * seen;
  miss.select(2, 1).zero_();  // along the floor only
  const at::Tensor spread = (centred * centred * seen).sum(1, true).clamp_min(1);
  const at::Tensor offset = miss.sum(1, true) / count;
  const at::Tensor velocity = (centred * seen * miss).sum(1, true) / spread;  // m a frame
  // A head that hardly travels is a person leaning, not walking: the weight rises from 0 at
  // min_mps of the tracked head's speed over the window to `weight` at twice that.
  const at::Tensor travel = (centred * seen * target).sum(1, true) / spread;  // m a frame
  const at::Tensor mps =
      travel.select(2, 0).square().add(travel.select(2, 2).square()).sqrt() * (1e6 / kFrameUs);
  const at::Tensor share =
      min_mps > 0 ? ((mps - min_mps) / min_mps).clamp(0, 1) : at::ones_like(mps);  // (B, 1)
  const at::Tensor move =
      weight * share.unsqueeze(-1) * (offset + velocity * centred);  // (B, N, 3)
  world->motion.translation.add_(move);
  world->fk.positions.add_(move.unsqueeze(2));
}

}  // namespace

void carry_window(const at::Tensor& translation, const at::Tensor& rotations,
                  std::span<const Observation> newest, const Vector3f& head_over_root,
                  at::Tensor* carried_translation, at::Tensor* carried_rotations) {
  torch::NoGradGuard no_grad;
  const int64_t n = translation.size(0), shift = static_cast<int64_t>(newest.size());
  FUSION_CHECK(shift >= 1 && shift < n, "carry_window: shift must be in [1, window)");
  const at::Tensor velocity = translation[n - 1] - translation[n - 2];
  const at::Tensor steps = at::arange(1, shift + 1, translation.options()).unsqueeze(1);
  at::Tensor fresh = translation[n - 1] + steps * velocity;  // (shift, 3)
  auto f = fresh.accessor<float, 2>();
  for (int64_t i = 0; i < shift; ++i) {
    const Observation& o = newest[static_cast<size_t>(i)];
    if (!(o.parts & kPartHead)) continue;
    f[i][0] = o.head.x() - head_over_root.x();
    f[i][2] = o.head.z() - head_over_root.z();
  }
  *carried_translation = at::cat({translation.narrow(0, shift, n - shift), fresh});
  *carried_rotations =
      at::cat({rotations.narrow(0, shift, n - shift),
               rotations[n - 1].unsqueeze(0).expand({shift, body::kNumJoints, 3, 3})});
}

// tick() reaches into sessions through this: their state under their locks; the generator, which
// only tick() uses (one tick at a time, the scheduler's thread), outside them.
struct TickAccess {
  // What a tick needs of a session, copied under its lock.
  struct Snapshot {
    int64_t anchor = 0;  // the session's re-anchor count when it was taken
    int64_t shift = 0;   // model frames since the last window ended (>= window: a first window)
    int64_t end_us = 0;  // the new window's last frame, client clock
    std::vector<Observation> observed;           // (window) resampled at the window's frames
    std::vector<uint8_t> given_way;              // (window) the hands are free for an action
    Observation first, newest;                   // the oldest the window covers, the newest stored
    at::Tensor translation, rotations;           // the last decoded world motion (window, 3) and
                                                 // (window, 55, 3, 3); undefined before one
    at::Tensor z;                                // (window, D) its noise
    at::Tensor adam_m, adam_v, adam_steps;       // its moments; undefined before a carried one
    at::Tensor features;                         // (window, D) its normalised features
    Vector3f head_over_root = Vector3f::Zero();  // its last frame's head minus translation
    std::vector<dno::ContactPair> contacts;      // window -1 until tick() knows its batch index
  };
  struct Prepared {
    Session* session;
    int64_t anchor;
    int64_t end_us;
    at::Tensor x0;      // (window, D) normalised warm start, in its canonical frame
    at::Tensor levels;  // (window,) int64 noise level per frame
    at::Tensor z;       // (window, D) the initial noise
    // Adam's moments, if carried: (window, D), (window, D) and (window, 1) update counts.
    at::Tensor adam_m, adam_v, adam_steps;
    at::Tensor targets, mask;             // (window, 13, 3) canonical, (window, 13)
    at::Tensor rotations, rotation_mask;  // (window, 3, 3, 3) canonical, (window, 3)
    float yaw;        // the canonical frame: heading of the window's first frame
    Vector3f origin;  // and the ground point under its pelvis, world
    std::vector<dno::ContactPair> contacts;
  };

  static bool prepare(const StreamModel& model, Session* s, Prepared* p);
  static bool snapshot(const StreamModel& model, Session* s, Snapshot* snap);
  static void warm_start(const StreamModel& model, const Snapshot& snap, at::Generator& generator,
                         Prepared* p);
  static void targets(const StreamModel& model, const Snapshot& snap, Prepared* p);
  static void finish(Session* s, const Prepared& p, const at::Tensor& z,
                     const dno::AdamMoments* moments, const at::Tensor& normalized,
                     const motion::Decoded& world, int64_t b, const Timings& solve, int64_t now_us);
};

StreamModel::StreamModel(diffusion::Prior prior, std::shared_ptr<const body::BodyModel> body,
                         StreamParams params, std::shared_ptr<const body::BodyModel> answer_body)
    : prior_(std::move(prior)),
      body_(std::move(body)),
      answer_body_(answer_body ? std::move(answer_body) : body_),
      torch_body_(*body_),
      params_(params) {
  prior_.freeze();  // a hand-built prior too (load_prior's already is)
  torch::NoGradGuard no_grad;
  const motion::Decoded mean = motion::decode_canonical(
      torch_body_, prior_.mean.to(at::kFloat).reshape({1, -1}).expand({2, -1}).contiguous());
  const at::Tensor rotations = mean.motion.local_rotations[0].contiguous();  // (55, 3, 3)
  const auto r = rotations.accessor<float, 3>();
  for (int j = 0; j < body::kNumJoints; ++j) {
    Matrix3f m;
    for (int a = 0; a < 3; ++a)
      for (int c = 0; c < 3; ++c) m(a, c) = r[j][a][c];
    if (j == 0) m = yaw_matrix<float>(-heading_angle<float>(m)) * m;  // its tilt alone
    standing_.axis_angle[j] = matrix_to_axis_angle<float>(m);
  }
  const float pelvis_height = mean.fk.positions[0][0][1].item<float>();
  standing_.translation = Vector3f(0, pelvis_height, 0) - body_->rest_positions()[body::kPelvis];
  // The same as features: the mean, standing still (no velocity, no turn, the pelvis over the
  // canonical origin), normalised.
  at::Tensor standing = prior_.mean.to(at::kFloat).reshape({-1}).clone();
  standing.narrow(0, motion::kRootVelocity, 3).zero_();
  standing.narrow(0, motion::kHeading, 6).copy_(matrix_to_rotation_6d(at::eye(3)));
  standing[motion::kJointPositions] = 0;
  standing[motion::kJointPositions + 2] = 0;
  standing_features_ = (standing - prior_.mean.reshape({-1})) / prior_.std.reshape({-1});
  body::FkFrame fk;
  body::forward_kinematics(*body_, standing_, &fk);
  standing_head_m_ = fk.positions[body::kHead].y();
}

HeightEstimator StreamModel::height_estimator() const {
  const auto& rest = body_->rest_positions();
  return HeightEstimator(params_.calibration, standing_head_m_,
                         (rest[body::kLeftWrist] - rest[body::kRightWrist]).norm(),
                         eye_offset(*body_), body_->height_m());
}

Session::Session(const StreamModel& model, float body_height_m, uint64_t seed)
    : model_(model),
      estimating_(body_height_m <= 0 && model.params().calibration.enabled && !model.own_body()),
      scale_((body_height_m > 0 ? body_height_m : model.answer_body().height_m()) /
             model.body().height_m()),
      height_(model.height_estimator()),
      buffer_(static_cast<int64_t>(model.params().window + 30) * kFrameUs),
      generator_(at::make_generator<at::CPUGeneratorImpl>(seed)) {}

BodyFrame Session::observe(const TrackerInput& input, int64_t now_us) {
  // The answer's body: the prior's, or the user's own (StreamModel::answer_body()).
  const body::BodyModel& body = model_.answer_body();
  const StreamParams& params = model_.params();
  const Observation user = to_observation(input, body, 1.0f);
  std::lock_guard lock(mutex_);
  if ((user.parts & kPartHead) && last_head_us_ >= 0 && user.time_us > last_head_us_) {
    // Against the last frame that had a head: a recentre often comes with lost tracking.
    const double jump = (user.head - last_head_).norm();
    const double dt = static_cast<double>(user.time_us - last_head_us_) * 1e-6;
    if (jump > params.recentre_m && jump > kFastestPerson * dt) {
      // Moved by the app, not by walking: start again at the new place.
      buffer_.clear();
      solved_ = false;
      answer_frames_.clear();
      feet_ = {};
      pose_filter_.reset();
      ++anchor_;
      ++recentres_;
    }
  }
  if (buffer_.push(user)) {
    ++frames_;
    if (user.parts & kPartHead) {
      last_head_ = user.head;
      last_head_us_ = user.time_us;
    }
    if (estimating_) {
      height_.observe(user);
      scale_ = height_.scale();
    }
  }
  // The body at the frame's predicted display time when it gave one: the trackers carried on at
  // their velocity, the window at that time. The velocity is taken over as long as the look
  // ahead, in whole model frames (at least one): carried further than the span it was measured
  // over, the tracking's noise comes out more than doubled (at 40 ms ahead, over one frame, the
  // answers' jitter was 1.4-1.9x the current pose's on the validation takes; over two, 1.3-1.4x).
  const int64_t at_us = input.display_time_us > user.time_us
                            ? std::min(input.display_time_us, user.time_us + kMaxLookAheadUs)
                            : user.time_us;
  const int64_t span_us = (at_us - user.time_us + kFrameUs - 1) / kFrameUs * kFrameUs;
  Observation o =
      at_model_size(at_us > user.time_us
                        ? extrapolated(user,
                                       buffer_.sample(user.time_us - span_us,
                                                      static_cast<int64_t>(params.max_gap_s * 1e6)),
                                       at_us)
                        : user,
                    body, answer_scale());
  // During an action the hands are the window's: the correction sees the head only.
  if (acting_locked(o.time_us))
    o.parts &= ~(kPartLeftWrist | kPartRightWrist | kPartLeftFingertips | kPartRightFingertips |
                 kPartLeftHandJoints | kPartRightHandJoints);
  last_input_us_ = now_us;
  std::array<float, 2> arm_weight{};
  for (int side = 0; side < 2; ++side) {
    if (!(o.parts & wrist_part(side))) {
      wrist_since_us_[side] = -1;
      continue;
    }
    if (wrist_since_us_[side] < 0) wrist_since_us_[side] = o.time_us;
    // A wrist seen from the start needs no easing in.
    const bool from_start = !solved_;
    const double since_s = static_cast<double>(o.time_us - wrist_since_us_[side]) * 1e-6;
    arm_weight[side] =
        from_start ? 1.0f : static_cast<float>(std::min(1.0, since_s / params.arm_blend_s));
  }
  const int64_t t0 = steady_now_us();
  body::Pose base;
  if (solved_) {
    // The head's speed over the last kHeadSpeedUs, which opens the smoothing (smoothing.h).
    const Observation before = buffer_.sample(user.time_us - kHeadSpeedUs, kHeadSpeedUs);
    const float head_speed =
        (user.parts & before.parts & kPartHead)
            ? (user.head - before.head).norm() / (static_cast<float>(kHeadSpeedUs) * 1e-6f)
            : 0.0f;
    base = pose_filter_.filter(pose_at(o.time_us), head_speed, o.time_us, params.smoothing);
  } else {
    base = standing_under(model_, o);
  }
  BodyFrame out;
  out.time_us = input.time_us;
  out.display_time_us = at_us;
  out.pose = correct(body, base, o, arm_weight, params.correction);
  if (acting_locked(o.time_us)) {
    // Every contact in force now, eased in over action_lead_s and out over action_tail_s, the
    // strongest first (each hand goes to the first contact that wants it).
    std::vector<SiteContact>& now = reaching_;
    now.clear();
    const double lead = std::max(1e-3, params.action_lead_s) * 1e6;
    const double tail = std::max(1e-3, params.action_tail_s) * 1e6;
    for (const TimedContact& c : action_) {
      const double t = static_cast<double>(o.time_us);
      const double w = t < c.start_us ? 1 - (static_cast<double>(c.start_us) - t) / lead
                       : t > c.end_us ? 1 - (t - static_cast<double>(c.end_us)) / tail
                                      : 1.0;
      if (w > 0) now.push_back({c.a, c.b, static_cast<float>(w)});
    }
    std::stable_sort(now.begin(), now.end(), [](const SiteContact& x, const SiteContact& y) {
      return x.weight > y.weight;
    });
    out.pose = reach(body, out.pose, now, params.correction);
  }
  if (params.foot_lock) out.pose = lock_feet_locked(o.time_us, out.pose);
  body::FkFrame fk;
  body::forward_kinematics(body, out.pose, &fk);
  out.timings = solve_;
  out.timings.correct_us = steady_now_us() - t0;
  out.timings.window_age_us = solved_ ? now_us - solved_at_us_ : 0;
  const float scale = answer_scale();
  for (int k = 0; k < body::kNumKeypoints; ++k) out.keypoints[k] = fk.positions[k] * scale;
  out.pose.translation *= scale;
  out.body_height_m = scale * body.height_m();
  for (int i = 0; i < kNumTracked; ++i)
    if (o.parts & tracked_part(i)) out.targets.push_back(tracked_position(o, i) * scale);
  return out;
}

body::Pose Session::lock_feet_locked(int64_t time_us, const body::Pose& pose) {
  const body::BodyModel& body = model_.answer_body();
  const StreamParams& params = model_.params();
  body::FkFrame fk;
  body::forward_kinematics(body, pose, &fk);
  const auto& rest = body.rest_positions();
  std::array<FootPlant, 2> plants{};
  for (int side = 0; side < 2; ++side) {
    FootState& f = feet_[static_cast<size_t>(side)];
    const int hip = side == 0 ? body::kLeftHip : body::kRightHip;
    const int knee = side == 0 ? body::kLeftKnee : body::kRightKnee;
    const int ankle = side == 0 ? body::kLeftAnkle : body::kRightAnkle;
    const int toe = side == 0 ? body::kLeftFoot : body::kRightFoot;
    const float leg = (rest[knee] - rest[hip]).norm() + (rest[ankle] - rest[knee]).norm();
    const float height = fk.positions[toe].y();
    // A step is over a millisecond early: three frames at 30 Hz are 99,999 us on the clock, and
    // a foot that came down on the last of them plants there rather than sliding one frame on.
    const double since_release_s =
        f.released_us < 0 ? 1e9 : std::max<double>(0, time_us - f.released_us) * 1e-6 + kStepSlackS;
    const double since_seen_s =
        f.seen_us < 0 ? 0.0 : std::max<double>(0, time_us - f.seen_us) * 1e-6;
    f.seen_us = time_us;
    if (f.planted && params.foot_follow_mps > 0) {
      Vector3f toward = fk.positions[ankle] - f.ankle;
      toward.y() = 0;
      const auto most = static_cast<float>(params.foot_follow_mps * since_seen_s);
      if (toward.norm() > most) toward *= most / toward.norm();
      f.ankle += toward;
    }
    if (f.planted) {
      const bool lifted = height > params.foot_release_m;
      // Beyond the leg's reach: the body has gone on, the foot must step.
      const bool out_of_reach =
          (f.ankle - fk.positions[hip]).norm() > static_cast<float>(params.foot_reach) * leg;
      // The window's foot has turned away from the planted one (turning on the spot).
      const Vector3f a = fk.rotations[ankle].col(2), b = f.rotation.col(2);
      const float yaw_between =
          std::atan2(a.x() * b.z() - a.z() * b.x(), a.x() * b.x() + a.z() * b.z());
      const bool turned = std::abs(yaw_between) > kFootTurn;
      if (lifted || out_of_reach || turned) {
        f.planted = false;
        f.released_us = time_us;
      }
    } else if (height < params.foot_plant_m && since_release_s >= params.foot_release_s) {
      // Planted where it stands (not while a release is still easing out: the foot would jump).
      f.planted = true;
      // At a step's end it plants where it came down (the landing's point), not where the
      // window's foot has gone on to since.
      f.ankle = f.landing_set ? Vector3f(f.landing.x(), fk.positions[ankle].y(), f.landing.z())
                              : fk.positions[ankle];
      f.landing_set = false;
      f.rotation = fk.rotations[ankle];
      if (params.foot_floor_m > 0) {
        // Where the captures' feet stand (StreamParams::foot_floor_m).
        const float toe_at = f.ankle.y() + (f.rotation * (rest[toe] - rest[ankle])).y();
        f.ankle.y() += static_cast<float>(params.foot_floor_m) - toe_at;
      }
    }
    FootPlant& plant = plants[static_cast<size_t>(side)];
    plant.ankle = f.ankle;
    plant.ankle_rotation = f.rotation;
    if (f.planted) {
      plant.weight = 1;
    } else if (f.released_us >= 0 && params.foot_release_s > 0) {
      // Counted again: a foot released by this very answer has a new released_us.
      const double since_s = std::max<double>(0, time_us - f.released_us) * 1e-6 + kStepSlackS;
      plant.weight = static_cast<float>(std::max(0.0, 1 - since_s / params.foot_release_s));
      if (plant.weight <= 0) f.landing_set = false;  // over, and not planted: the window's leg
      if (params.foot_step_m > 0 && plant.weight > 0) {
        // A step: the foot lifts where it stood, swings to the window's ankle and comes down on
        // it, eased in and out. The swing waits for the lift and the foot is down only once it
        // has arrived, so it does not move along the floor (that is skating). The toe clears the
        // lower of its two heights (or the floor, for a toe the window put below it) by
        // foot_step_m, whatever the foot's turn. At the end the target is the window's own ankle,
        // which the leg already has, so the foot passes to the window's leg without a jump.
        const float u = 1 - plant.weight;
        const float swing = smoothstep((u - kStepLift) / (1 - kStepLift - kStepLand));
        const float lift = smoothstep(u / kStepLift) * smoothstep((1 - u) / kStepLand);
        // The landing comes down where the window's ankle was when it began.
        if (u >= 1 - kStepLand && !f.landing_set) {
          f.landing = fk.positions[ankle];
          f.landing_set = true;
        }
        Vector3f window_ankle = fk.positions[ankle];
        if (f.landing_set) {
          window_ankle.x() = f.landing.x();
          window_ankle.z() = f.landing.z();
        }
        const Eigen::Quaternionf turned =
            Eigen::Quaternionf(f.rotation).slerp(swing, Eigen::Quaternionf(fk.rotations[ankle]));
        const Vector3f foot = rest[toe] - rest[ankle];
        const Vector3f toe_offset = turned * foot;
        const float start_toe = f.ankle.y() + (f.rotation * foot).y();
        const float low_toe = std::min(start_toe, height);
        const float toe_lift = lift * (std::max(low_toe, static_cast<float>(params.foot_floor_m)) -
                                       low_toe + static_cast<float>(params.foot_step_m));
        Vector3f target = f.ankle + swing * (window_ankle - f.ankle);
        target.y() = std::max(target.y(), low_toe + toe_lift - toe_offset.y());
        plant.ankle = target;
        plant.ankle_rotation = turned.toRotationMatrix();
        plant.weight = 1;
      }
    }
  }
  return plant_feet(body, pose, plants);
}

body::Pose Session::pose_at(int64_t time_us) const {
  // Between the two answer frames around time_us (held before the first and after the last:
  // carrying the last two frames' motion on for 100 ms put the answered legs 0-15% further
  // from the capture on the validation clips, in process).
  const double f = std::clamp(static_cast<double>(time_us - answer_from_us_) / kFrameUs, 0.0,
                              static_cast<double>(answer_frames_.size() - 1));
  const auto i = std::min(static_cast<size_t>(f), answer_frames_.size() - 1);
  const size_t k = std::min(i + 1, answer_frames_.size() - 1);
  const auto w = static_cast<float>(f - static_cast<double>(i));
  const AnswerFrame& a = answer_frames_[i];
  const AnswerFrame& b = answer_frames_[k];
  body::Pose pose;
  pose.translation = (1 - w) * a.translation + w * b.translation;
  for (int j = 0; j < body::kNumJoints; ++j)
    pose.axis_angle[j] =
        quaternion_to_axis_angle<float>(a.rotations[j].slerp(w, b.rotations[j]).coeffs());
  return pose;
}

bool Session::due() const {
  std::lock_guard lock(mutex_);
  if (buffer_.empty()) return false;
  const StreamParams& params = model_.params();
  const int64_t observed_end_us = end_us_ - params.lookahead_frames * kFrameUs;
  return !solved_ || buffer_.newest().time_us - observed_end_us >= params.hop * kFrameUs;
}

int64_t Session::recentres() const {
  std::lock_guard lock(mutex_);
  return recentres_;
}

int64_t Session::frames_observed() const {
  std::lock_guard lock(mutex_);
  return frames_;
}

std::vector<std::array<Vector3f, body::kNumKeypoints>> Session::window_keypoints(
    int64_t* end_us) const {
  std::lock_guard lock(mutex_);
  std::vector<std::array<Vector3f, body::kNumKeypoints>> out;
  if (end_us != nullptr) *end_us = end_us_;
  if (!solved_) return out;
  const auto k = window_keypoints_.accessor<float, 3>();
  out.resize(static_cast<size_t>(k.size(0)));
  for (int64_t i = 0; i < k.size(0); ++i)
    for (int j = 0; j < body::kNumKeypoints; ++j)
      out[i][j] = Vector3f(k[i][j][0], k[i][j][1], k[i][j][2]) * scale_;
  return out;
}

float Session::body_height_m() const {
  std::lock_guard lock(mutex_);
  return scale_ * model_.body().height_m();
}

int64_t Session::newest_time_us() const {
  std::lock_guard lock(mutex_);
  return buffer_.empty() ? -1 : buffer_.newest().time_us;
}

void Session::act(std::vector<TimedContact> contacts) {
  std::lock_guard lock(mutex_);
  action_ = std::move(contacts);
  reaching_.reserve(action_.size());
  if (action_.empty()) {
    action_to_us_ = -1;
    return;
  }
  int64_t first = action_.front().start_us, last = action_.front().end_us;
  for (const TimedContact& c : action_) {
    first = std::min(first, c.start_us);
    last = std::max(last, c.end_us);
  }
  const StreamParams& params = model_.params();
  action_from_us_ = first - static_cast<int64_t>(params.action_lead_s * 1e6);
  action_to_us_ = last + static_cast<int64_t>(params.action_tail_s * 1e6);
}

bool Session::acting(int64_t time_us) const {
  std::lock_guard lock(mutex_);
  return acting_locked(time_us);
}

int64_t Session::last_input_us() const {
  std::lock_guard lock(mutex_);
  return last_input_us_;
}

bool TickAccess::prepare(const StreamModel& model, Session* s, Prepared* p) {
  Snapshot snap;
  if (!snapshot(model, s, &snap)) return false;
  // The tensor work runs without the session's lock, so a tracker frame arriving meanwhile is
  // answered without waiting for the tick.
  p->session = s;
  p->anchor = snap.anchor;
  p->end_us = snap.end_us;
  p->contacts = std::move(snap.contacts);
  warm_start(model, snap, s->generator_, p);
  targets(model, snap, p);
  return true;
}

bool TickAccess::snapshot(const StreamModel& model, Session* s, Snapshot* snap) {
  const StreamParams& params = model.params();
  const int n = params.window;
  const auto max_gap = static_cast<int64_t>(params.max_gap_s * 1e6);
  std::lock_guard lock(s->mutex_);
  if (s->buffer_.empty()) return false;
  snap->anchor = s->anchor_;
  const int64_t newest = s->buffer_.newest().time_us;
  const int64_t ahead_us = params.lookahead_frames * kFrameUs;
  snap->shift = s->solved_ ? (newest - (s->end_us_ - ahead_us)) / kFrameUs : n;
  if (s->solved_ && snap->shift < params.hop) return false;
  snap->end_us = snap->shift >= n ? newest + ahead_us : s->end_us_ + snap->shift * kFrameUs;
  const int64_t start = snap->end_us - (n - 1) * kFrameUs;
  // The buffer holds the user's size; the window is the default body's, at today's estimate.
  const float scale = s->scale_;
  snap->newest = at_model_size(s->buffer_.newest(), model.body(), scale);
  snap->first = at_model_size(
      s->buffer_.sample(snap->shift >= n ? std::max(start, s->buffer_.oldest().time_us) : start,
                        max_gap),
      model.body(), scale);
  snap->observed.resize(static_cast<size_t>(n));
  snap->given_way.assign(static_cast<size_t>(n), 0);
  for (int i = 0; i < n; ++i) {
    const int64_t time = start + i * kFrameUs;
    // Past the newest observation: the look-ahead, nothing to track.
    if (time <= newest)
      snap->observed[i] = at_model_size(s->buffer_.sample(time, max_gap), model.body(), scale);
  }
  if (snap->shift < n) {
    // Tensors are replaced by finish(), never written, so holding them is safe.
    snap->translation = s->motion_translation_;
    snap->rotations = s->motion_rotations_;
    snap->features = s->features_;
    snap->z = s->z_;
    snap->adam_m = s->adam_m_;
    snap->adam_v = s->adam_v_;
    snap->adam_steps = s->adam_steps_;
    const auto k = s->window_keypoints_.accessor<float, 3>();
    const auto tr = s->motion_translation_.accessor<float, 2>();
    for (int a = 0; a < 3; ++a) snap->head_over_root[a] = k[n - 1][body::kHead][a] - tr[n - 1][a];
  }
  // A live action: its contacts on the frames they cover; the hands give way around them.
  if (s->action_to_us_ >= start) {
    for (int i = 0; i < n; ++i) {
      const int64_t time = start + i * kFrameUs;
      for (const TimedContact& c : s->action_)
        if (time >= c.start_us && time <= c.end_us) snap->contacts.push_back({c.a, c.b, i});
      snap->given_way[i] = s->acting_locked(time) ? 1 : 0;
    }
  } else if (!s->action_.empty()) {
    s->action_.clear();  // over and out of the window
  }
  return true;
}

void TickAccess::warm_start(const StreamModel& model, const Snapshot& snap,
                            at::Generator& generator, Prepared* p) {
  torch::NoGradGuard no_grad;
  const StreamParams& params = model.params();
  const int64_t n = params.window, d = motion::kFeatureDim;
  const bool first_window = snap.shift >= n;
  at::Tensor translation, rotations;
  if (first_window) {
    // The data's mean features, standing still (no velocity, the pelvis over the origin at the
    // mean height, no turn) under the head, facing its heading: every feature within a few of
    // its standard deviations, where the prior answers it.
    const Observation& o = snap.first.parts ? snap.first : snap.newest;
    p->yaw = 0;
    p->origin = Vector3f::Zero();
    anchor(o, &p->origin, &p->yaw);
    p->x0 = model.standing_features().unsqueeze(0).expand({n, d}).contiguous();
    p->z = at::randn({n, d}, generator);
    p->levels = at::full({n}, params.noise_t, at::kLong);
    if (params.carry_moments) {  // Adam's own start
      p->adam_m = at::zeros({n, d});
      p->adam_v = at::zeros({n, d});
      p->adam_steps = at::zeros({n, 1});
    }
    return;
  } else {
    const std::span<const Observation> newest(snap.observed.data() + (n - snap.shift),
                                              static_cast<size_t>(snap.shift));
    carry_window(snap.translation, snap.rotations, newest, snap.head_over_root, &translation,
                 &rotations);
    p->z = at::cat(
        {snap.z.narrow(0, snap.shift, n - snap.shift), at::randn({snap.shift, d}, generator)});
    if (params.carry_moments) {
      // Shifted with the noise; the new frames at Adam's start (starting them from the newest
      // solved frame's second moment and count was measured and put every moving clip further:
      // README, "Adam's decay rates, a new frame's moments and the window's noise level").
      const auto shifted = [&](const at::Tensor& t, int64_t width) {
        if (!t.defined()) return at::zeros({n, width});
        return at::cat({t.narrow(0, snap.shift, n - snap.shift), at::zeros({snap.shift, width})});
      };
      p->adam_m = shifted(snap.adam_m, d);
      p->adam_v = shifted(snap.adam_v, d);
      p->adam_steps = shifted(snap.adam_steps, 1);
    }
  }
  p->x0 = encoded_motion(model, translation, rotations, &p->yaw, &p->origin);
  if (!first_window && snap.features.defined()) {
    // What does not depend on the canonical frame (the root's tilt, the joints' rotations and
    // positions relative to the pelvis, the contacts) is carried as the prior said it, not as
    // decoding and encoding it again says: a rotation's 6D is not orthonormal as predicted, and
    // on the features whose spread in the data is tiny (the collars, the spine) the difference
    // is ten standard deviations and more, where the prior answers with nonsense.
    const int64_t shift = snap.shift;
    const at::Tensor kept = at::cat({snap.features.narrow(0, shift, n - shift),
                                     snap.features[n - 1].unsqueeze(0).expand({shift, d})});
    const auto copy = [&](int64_t from, int64_t to) {
      p->x0.narrow(1, from, to - from).copy_(kept.narrow(1, from, to - from));
    };
    copy(motion::kRootOrientation, motion::kHeading);
    copy(motion::kLocalRotations, motion::kJointPositions);
    copy(motion::kJointPositions + 3, d);
  }
  // Noise levels: past_noise_t, rising to noise_t over the newest ramp_frames.
  const int64_t ramp = std::clamp<int64_t>(params.ramp_frames, 1, n);
  const double past = first_window ? params.noise_t : params.past_noise_t;
  const at::Tensor rise =
      ((at::arange(n, at::kDouble) - static_cast<double>(n - ramp) + 1) / ramp).clamp(0, 1);
  p->levels = (past + (params.noise_t - past) * rise).round().to(at::kLong);
}

void TickAccess::targets(const StreamModel& model, const Snapshot& snap, Prepared* p) {
  const int n = model.params().window;
  // Targets in the window's canonical frame.
  const Matrix3f unyaw = yaw_matrix<float>(-p->yaw);
  p->targets = at::zeros({n, kNumTracked, 3});
  p->mask = at::zeros({n, kNumTracked});
  p->rotations = at::zeros({n, 3, 3, 3});
  p->rotation_mask = at::zeros({n, 3});
  auto t = p->targets.accessor<float, 3>();
  auto m = p->mask.accessor<float, 2>();
  auto r = p->rotations.accessor<float, 4>();
  auto rm = p->rotation_mask.accessor<float, 2>();
  for (int i = 0; i < n; ++i) {
    const Observation& o = snap.observed[i];
    for (int k = 0; k < kNumTracked; ++k) {
      if (!(o.parts & tracked_part(k))) continue;
      const Vector3f c = unyaw * (tracked_position(o, k) - p->origin);
      for (int a = 0; a < 3; ++a) t[i][k][a] = c[a];
      m[i][k] = k < 3 ? 1.0f : static_cast<float>(model.params().fingertip_weight);
    }
    for (int k = 0; k < 3; ++k) {
      if (!(o.parts & tracked_part(k))) continue;
      const Matrix3f c = unyaw * (k == 0 ? o.head_rotation : o.wrist_rotation[k - 1]);
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) r[i][k][a][b] = c(a, b);
      rm[i][k] = 1;
    }
    if (snap.given_way[i]) {  // the head only: the hands are the action's
      for (int k = 1; k < kNumTracked; ++k) m[i][k] = 0;
      rm[i][1] = rm[i][2] = 0;
    }
  }
}

void TickAccess::finish(Session* s, const Prepared& p, const at::Tensor& z,
                        const dno::AdamMoments* moments, const at::Tensor& normalized,
                        const motion::Decoded& world, int64_t b, const Timings& solve,
                        int64_t now_us) {
  const int n = static_cast<int>(z.size(1));
  const at::Tensor rotations = world.motion.local_rotations[b].contiguous();  // (N, 55, 3, 3)
  const at::Tensor translation = world.motion.translation[b].contiguous();    // (N, 3)
  auto rot = rotations.accessor<float, 4>();
  auto tr = translation.accessor<float, 2>();
  // The frames answers can fall on until the next tick: the look-ahead and a few hops before it.
  const StreamParams& params = s->model_.params();
  const int count = std::min(n, params.lookahead_frames + 3 * params.hop + 2);
  std::vector<Session::AnswerFrame> frames(static_cast<size_t>(count));
  for (int i = 0; i < count; ++i) {
    const int f = n - count + i;
    frames[i].translation = Vector3f(tr[f][0], tr[f][1], tr[f][2]);
    for (int j = 0; j < body::kNumJoints; ++j) {
      Matrix3f m;
      for (int a = 0; a < 3; ++a)
        for (int c = 0; c < 3; ++c) m(a, c) = rot[f][j][a][c];
      frames[i].rotations[j] = Eigen::Quaternionf(m).normalized();
    }
  }
  std::lock_guard lock(s->mutex_);
  if (s->anchor_ != p.anchor) return;  // re-anchored while this tick ran: its window is elsewhere
  s->z_ = z[b].clone();
  if (moments != nullptr) {
    s->adam_m_ = moments->m[b].clone();
    s->adam_v_ = moments->v[b].clone();
    s->adam_steps_ = moments->steps[b].clone();
  }
  s->end_us_ = p.end_us;
  s->answer_frames_ = std::move(frames);
  s->answer_from_us_ = p.end_us - (count - 1) * kFrameUs;
  s->window_keypoints_ = world.fk.positions[b].detach().contiguous();
  s->motion_translation_ = world.motion.translation[b].detach().contiguous();
  s->motion_rotations_ = world.motion.local_rotations[b].detach().contiguous();
  s->features_ = normalized[b].detach().contiguous();
  s->solved_ = true;
  s->solved_at_us_ = now_us;
  s->solve_ = solve;
}

TickStats tick(const StreamModel& model, std::span<Session* const> sessions, int steps,
               int64_t now_us) {
  const int64_t t0 = steady_now_us();
  std::vector<TickAccess::Prepared> prepared;
  for (Session* s : sessions) {
    TickAccess::Prepared p;
    if (TickAccess::prepare(model, s, &p)) prepared.push_back(std::move(p));
  }
  TickStats stats;
  if (prepared.empty()) return stats;
  const StreamParams& params = model.params();
  std::vector<at::Tensor> z, x0, levels, targets, mask, rotations, rotation_mask;
  std::vector<float> yaw, origin;
  for (const auto& p : prepared) {
    z.push_back(p.z);
    x0.push_back(p.x0);
    levels.push_back(p.levels);
    targets.push_back(p.targets);
    mask.push_back(p.mask);
    rotations.push_back(p.rotations);
    rotation_mask.push_back(p.rotation_mask);
    yaw.push_back(p.yaw);
    origin.insert(origin.end(), {p.origin.x(), p.origin.y(), p.origin.z()});
  }
  const at::Tensor all_targets = at::stack(targets), all_mask = at::stack(mask);
  std::vector<dno::Point> points;
  for (int k : kTracked) points.push_back({dno::Point::kKeypoint, k});
  std::vector<dno::ContactPair> contacts;
  for (size_t b = 0; b < prepared.size(); ++b)
    for (dno::ContactPair c : prepared[b].contacts) {
      c.window = static_cast<int>(b);
      contacts.push_back(c);
    }
  dno::Task task = {dno::likelihood(),
                    dno::decorrelation(),
                    dno::foot_skating(),
                    dno::foot_height(),
                    dno::close(points, all_targets, all_mask),
                    dno::orientation({kOriented[0], kOriented[1], kOriented[2]},
                                     at::stack(rotations), at::stack(rotation_mask))};
  if (!contacts.empty()) task.push_back(dno::contact(std::move(contacts)));
  dno::Stage stage;
  stage.steps = std::max(1, steps);
  stage.ddim_steps = params.ddim_steps;
  stage.learning_rate = params.learning_rate;
  stage.beta1 = params.adam_beta1;
  stage.beta2 = params.adam_beta2;
  stage.warmup = 0;
  stage.decay = 0;
  stage.weights = {{dno::kLikelihood, params.prior_weight},
                   {dno::kFoot, params.prior_weight},
                   {dno::kFootHeight, params.prior_weight},
                   {dno::kDecorrelation, 1.0},
                   {dno::kClose, 1.0},
                   {dno::kOrientation, params.orientation_weight},
                   {dno::kContact, params.contact_weight}};
  const dno::WarmStart warm{at::stack(x0), at::stack(levels)};
  dno::AdamMoments moments;
  if (params.carry_moments) {
    std::vector<at::Tensor> m, v, counts;
    for (const auto& p : prepared) {
      m.push_back(p.adam_m);
      v.push_back(p.adam_v);
      counts.push_back(p.adam_steps);
    }
    moments = {at::stack(m), at::stack(v), at::stack(counts)};
  }
  const dno::DnoResult result = dno::optimize(model.prior(), model.torch_body(), task, at::stack(z),
                                              {"stream", {stage}, 0, params.bf16}, &warm,
                                              params.carry_moments ? &moments : nullptr);
  // What the tick keeps (the decoded window, its features) is only read again, never part of a
  // graph: inference tensors, without autograd's version counting. The warm start and the
  // chain's inputs stay ordinary tensors, since the next optimise step saves them for backward.
  torch::InferenceMode inference;
  const at::Tensor tick_origins = at::tensor(origin).view({-1, 3}), tick_yaws = at::tensor(yaw);
  at::Tensor origins = tick_origins, yaws = tick_yaws;
  if (params.align_window)
    align_to_head(model, result.features, all_targets, all_mask, &yaws, &origins);
  motion::Decoded world = motion::decode(model.torch_body(), result.features, {yaws, origins});
  if (params.speed_fit > 0)
    fit_speed(all_targets, all_mask, tick_yaws, tick_origins, params.speed_fit,
              params.speed_fit_min_mps, &world);
  const at::Tensor normalized = (result.features - model.prior().mean) / model.prior().std;
  stats.sessions = static_cast<int>(prepared.size());
  stats.steps = stage.steps;
  stats.duration_us = steady_now_us() - t0;
  const Timings solve{0, 0, stats.duration_us, stats.steps};
  for (size_t b = 0; b < prepared.size(); ++b)
    TickAccess::finish(prepared[b].session, prepared[b], result.z,
                       params.carry_moments ? &moments : nullptr, normalized, world,
                       static_cast<int64_t>(b), solve, now_us + stats.duration_us);
  return stats;
}

StepController::StepController(const StreamParams& params)
    : min_(std::max(1, params.min_steps)),
      max_(std::max(min_, params.max_steps)),
      steps_(max_),
      budget_us_(static_cast<int64_t>(params.hop * kFrameUs * params.tick_budget)) {}

void StepController::record(int64_t tick_us) {
  if (tick_us > budget_us_) {
    // In proportion: a tick of many sessions at many steps can overrun several times over, and
    // one step less a tick would take as many late ticks to recover (window age).
    const auto scaled = static_cast<int>(static_cast<int64_t>(steps_) * budget_us_ / tick_us);
    steps_ = std::max(min_, std::min(steps_ - 1, scaled));
  } else if (2 * tick_us < budget_us_) {
    steps_ = std::min(max_, steps_ + 1);
  }
}

}  // namespace fusion::stream
