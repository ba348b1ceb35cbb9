// The streaming solver: sliding-window, warm-started noise optimisation for many sessions.
//
// Each Session keeps the last seconds of tracker observations and a window of `window` model
// frames (30 fps) ending at the newest observation: the decoded motion and the noise that
// decoded it. A tick (tick() below, one batched pass for every due session) warm-starts each
// window in motion space, where shifting is exact: the last decoded motion is shifted by the
// frames that have passed and extrapolated over the new ones (constant root velocity, last pose
// held), re-encoded in its own canonical frame (heading and ground point of its first frame, as
// training windows are), and noised again per frame, from past_noise_t on the frames already
// solved up to noise_t on the newest (the previous noise shifted, fresh noise for the new
// frames). A few Adam steps on that noise, through a one-pass (or K-pass) chain with per-frame
// noise levels, pull the decoded motion towards the observations (head and wrists by position
// and orientation; fingertips at fingertip_weight, 0 by default). Each frame stays in the window
// for window / hop ticks, so it is refined many times.
//
// Every tracker frame is answered at once (Session::observe): the newest decoded frame, made to
// meet that frame by the analytic correction (correction.h). Nothing queues: a tick always
// starts from the newest observation, and a late tick only means a larger shift.
//
// StreamModel is immutable and shared; Session is thread-safe (one mutex, never held during the
// network pass); tick() may run on one thread while transports call observe() on others.
#pragma once

#include <ATen/core/Tensor.h>

#include <array>
#include <memory>
#include <mutex>
#include <span>
#include <vector>

#include "body/body_model.h"
#include "body/kinematics.h"
#include "body/kinematics_torch.h"
#include "core/fixed_vector.h"
#include "diffusion/trainer.h"
#include "stream/calibration.h"
#include "stream/correction.h"
#include "stream/observation.h"
#include "stream/smoothing.h"

namespace fusion::stream {

inline constexpr int64_t kFrameUs = 33'333;  // one model frame (30 fps), rounded
// The furthest ahead of its tracker frame a body is answered (a predicted display time).
inline constexpr int64_t kMaxLookAheadUs = 200'000;

// The motion a tick warm-starts from, before it is encoded and noised: the last decoded world
// window (translation (N, 3), local rotations (N, 55, 3, 3)) shifted by the newest.size()
// frames that have passed (1 <= shift < N); its new frames hold its last pose, carried under the
// observed head where `newest` (one observation per new frame, oldest first) has one (the
// trackers say where the body went), else at the last root velocity. `head_over_root`: the
// last frame's head minus its translation.
void carry_window(const at::Tensor& translation, const at::Tensor& rotations,
                  std::span<const Observation> newest, const Eigen::Vector3f& head_over_root,
                  at::Tensor* carried_translation, at::Tensor* carried_rotations);

struct StreamParams {
  // Frames in the optimised window (1.3 s). A tick's cost grows with its frames, and a short
  // window's steps converge where a long one's few never do: at about equal tick time,
  // 40 frames and 6 steps put the answered legs at 0.65-0.81 of standing legs' error on the
  // validation clips, where 120 frames and 2 steps gave 0.89-1.09 (README, "The window that
  // converges").
  int window = 40;
  int hop = 3;         // new frames that make a session due for a tick
  int ddim_steps = 1;  // K of the chain inside the loop
  int min_steps = 1;   // optimiser steps per tick, adapted between these
  int max_steps = 8;
  // Measured best of 0.05, 0.1 and 0.2 (README, streaming designs); with the moments carried
  // (below), 0.4 was no nearer (README, "Adam's moments carried from tick to tick").
  double learning_rate = 0.2;
  // Each solved window is moved along the floor so that its head meets the tracked head on
  // average (the prior does not see where a window stands; see tick()).
  bool align_window = true;
  // Then this weight of the head's remaining miss along the floor, fitted as an offset and a
  // velocity over the window, moves the window's root, so the next tick starts at the tracked
  // speed (fit_speed in solver.cc; 0: off; with align_window off, its offset still places the
  // window). Only for a head that travels: the weight is scaled from 0 at speed_fit_min_mps of
  // the tracked head's speed over the window to all of it at twice that (0: no gate). A person who
  // stands and leans moves the head, not the root: ungated, the one-hand raises' legs went from
  // 0.43 to 0.59 of standing legs' error at 3 steps a tick. Validation split, in process, the six
  // contents' mean at 2 / 3 steps a tick: 0.646 / 0.603 without, 0.631 / 0.585 with (README, "A
  // window at the tracked speed").
  double speed_fit = 1.0;
  double speed_fit_min_mps = 0.4;
  // The likelihood, foot and foot-height weights. With the orientation weight, a flat optimum at
  // fingertip_weight 0: validation split, in process, 5 steps a tick, 12 takes of each content,
  // ten balances (prior 0.05-1, orientation 5-43) within 0.607-0.635 of standing legs' error
  // (mean of six; 0.623 here). The orientation weight is what leans those who stand back (the
  // one-hand raise's answered head 0.53 cm behind the pelvis at 43, 0.08 ahead at 5); orientation
  // 5 with prior 1 was 0.000-0.016 nearer at 3-8 steps with more jitter, and is not the default
  // (README, "The balance of the tick's terms").
  double prior_weight = 0.1;
  // The tracked head's and wrists' rotations against the window's (a squared rotation-matrix
  // difference, beside the positions' L1 in metres at 1). Validation split, in process, 90 Hz,
  // 3 steps a tick, 12 takes of each content: legs over standing legs' 0.650 at 1 -> 0.642 at 10
  // (mean of six), the run's 0.737 -> 0.701 (nearer on 10 of 12 takes: the legs' shape, not the
  // pelvis's place); 5 and 20 no nearer than 10 on three takes of each (README, "Where the
  // streamed legs' error is").
  double orientation_weight = 10.0;
  // Each tracked fingertip's weight in the window's position term, against the head's and the
  // wrists' 1. The answers reach the fingertips anyway, by the correction's CCD. At 1 the ten
  // fingertips were 10 of the term's 13 points; at 0 the head's and wrists' positions weigh 13/3
  // times their old share against the orientation and prior terms, and those who stand no longer
  // lean back (at 1 the answered head was behind the pelvis, the more so the more steps):
  // validation split, in process, 12 takes of each content, legs over standing legs' mean of six at
  // 3 / 5 / 8 steps a tick 0.642 / 0.637 / 0.627 at 1, 0.643 / 0.623 / 0.607 at 0, the one-hand
  // raise nearer on 12 of 12 takes at 8 steps (README, "The fingertips in the tick").
  double fingertip_weight = 0.0;
  double contact_weight = 1.0;  // L_contact of a live action, against close's 1
  double action_lead_s = 0.4;   // the hands leave their tracked targets this early for an action
  double action_tail_s = 0.4;   // and come back this long after it
  double max_gap_s = 0.25;      // observations further apart are not interpolated
  double arm_blend_s = 0.3;     // a regained wrist eases back in over this long
  double tick_budget = 0.8;     // fraction of hop frames' time a tick may take before steps drop
  // Noise levels of the warm start: the newest frames at noise_t, the frames already solved at
  // past_noise_t, rising linearly over the newest ramp_frames. Equal levels noise the whole
  // window alike (SDEdit-style); a lower past keeps what earlier ticks solved (a rolling,
  // diffusion-forcing window; at 0 it is clean context, kept as solved). A first window starts
  // from the standing pose under the head, at noise_t.
  // Design A, the whole window at one level (chosen on the validation split over B, a past at 50
  // rising to 250), at 275: the longer-trained prior pulls a noised window back to the motion it
  // holds, and takes more noise to let the trackers move the legs (README, "Takes that go on":
  // 0.64 / 0.62 / 0.77 / 0.66 of standing legs' error on the validation windows, walk, run and
  // turn at 275, against 0.67 / 0.75 / 0.84 / 0.79 at 200).
  int noise_t = 275;
  int past_noise_t = 275;
  int ramp_frames = 30;
  bool bf16 = false;  // the tick's network passes in bf16 (dno::Schedule::bf16)
  // Adam's moments of each frame's noise carried from tick to tick, shifted with the window (a
  // frame enters with none and its own count), instead of a fresh optimiser each tick, whose
  // first updates move every coordinate by the learning rate whatever its gradient. Validation
  // split, in process, 3 steps a tick, 12 takes of each content: legs over standing legs' mean
  // of six 0.638 fresh, 0.620 carried (the walk nearer on 10 of 12 takes), the jitter lower on
  // all six; through the service 0.648 against 0.632 (README, "Adam's moments carried from tick
  // to tick").
  bool carry_moments = true;
  // Adam's decay rates of its first and second moments (dno::Stage::beta1, beta2): torch's.
  // Validation split, in process, 3 steps a tick, 12 takes of each content: mean of six 0.622
  // here, 0.626 with beta1 0.95, 0.624 with beta2 0.99 (README, "Adam's decay rates, a new
  // frame's moments and the window's noise level").
  double adam_beta1 = 0.9;
  double adam_beta2 = 0.999;
  // The window reaches this many frames past the newest observation: the prior's own guess of
  // what comes next (no targets there, the highest noise level), so frames that arrive between
  // ticks are answered from the window at their own time instead of from a frozen last frame.
  // 0 (answers between ticks hold the newest solved frame): with today's prior the guessed
  // frames raise the answered stream's skating (README, streaming designs).
  int lookahead_frames = 0;
  // A head that moves further than this between two frames, and faster than a person can
  // (10 m/s), was moved by the app (an OpenXR reference-space recentre, a teleport): the
  // session re-anchors, dropping its window and history, and starts again where the head is.
  double recentre_m = 1.0;
  // Foot locking in the answers: a foot whose toe is below foot_plant_m (the floor is y = 0)
  // plants and stays where it stood while the body slides under the head between ticks; it is
  // released when its toe lifts above foot_release_m, its hip is further than foot_reach leg
  // lengths away, or the window's foot turns 40 degrees away, and steps back to the window's
  // leg over foot_release_s (foot_step_m below; no new plant until it has).
  // 5 cm is the skating metric's own height (motion::skating_ratio): at 4 cm feet slid between
  // the two (validation split, in process: skating 21 -> 14% on the walk, 11 -> 6% on the
  // windows, the legs' error within 5%).
  bool foot_lock = true;
  double foot_plant_m = 0.05;
  double foot_release_m = 0.07;
  double foot_release_s = 0.1;
  // A planted foot creeps along the floor toward the window's foot at most this fast (m/s;
  // 0: it stays where it stood), so that a foot planted where an early window put it does not
  // hold the leg there while later windows put it elsewhere. Under the skating metric's 0.5 m/s
  // (validation one-hand waves: 0.67 of standing legs' error without, 0.53 with).
  double foot_follow_mps = 0.1;
  // A released foot goes to the window's foot by a step rather than along the floor: over
  // foot_release_s it lifts where it stood until its toe is this high (m) above the lower of
  // where it stood and where it goes (or above foot_floor_m, for a toe the window put below it),
  // swings to the window's ankle while lifted, and comes down over the step's last 15% where
  // the window's ankle was when the landing began, and plants there: it does not move along
  // the floor at any rate (the window's foot goes on with the body meanwhile; a landing that
  // followed it slid for a frame at 72 Hz). 0: the leg's joints are blended from the
  // planted leg to the window's instead, and a foot the window holds low slides along the floor
  // while they are. A planted foot further from its hip than foot_reach leg lengths is released (at
  // least 1: a straight leg could not hold a foot planted any nearer, and it would step every
  // release). Every release lifts the full foot_step_m, whatever the distance (a foot turned on
  // the spot too; letting it pivot instead changed nothing measurable). The step's frames fall
  // at the answers' times, and the first answer at or past its end plants the foot where it
  // came down if the window's is down (a millisecond's slack for the frames' whole-microsecond
  // clocks, so that three frames at 30 Hz and nine at 90 Hz end it).
  // This shape since stop 36 (stop 33's arc lifted the ankle 0.08 m by a sine of the swing's
  // progress, so a foot near the floor moved along it at both ends; README, "Feet that lift
  // before they swing"). foot_reach 1.0 since stop 55 (1.02 since stop 33, 1.05 before; "Feet
  // that step"): a foot held until its leg is straight trails the body less on a turn, 0.69 ->
  // 0.64 of standing legs' error through the service on the validation turns (README, "Steps
  // over the floor").
  // 0.03 m over the floor height since stop 55 (0.065 over the floor at 0 before): a step lifts
  // while the capture's foot is often still down (a fifth of a walk's contact frames), and the
  // lower it lifts, the nearer it stays. Measured from the floor height, a 3 cm step clears the
  // skating metric's 5 cm even at 0.88 of the body's size, where stop 54's 5 cm over the floor
  // at 0 skated 15.5% on a walk. Validation split, 3 takes of each content: feet in contact on
  // the walk and the turn 1.81 / 1.72 -> 1.16 / 1.12 cm in process at 90 Hz, and 1.90 / 2.12
  // -> 1.31 / 1.34 through the service, no skating in either (README, "Steps over the floor").
  double foot_step_m = 0.03;
  double foot_reach = 1.0;
  // A foot plants with its toe joint this high above the floor (m at the default body's size;
  // 0: where the window's foot is): a toe the window put lower is raised to it, the ankle raised
  // and the knee bent to hold it, and one it put higher (under foot_plant_m) brought down. The
  // captures' toe joints stand 4.3 cm up (the validation split's standing takes, feet in
  // contact), the default body's sites put them at 2 cm, and the window's toes come down
  // anywhere from 8 cm under the floor to 5 cm over it. No lower than this since stop 54
  // (README, "Feet on the captures' floor"); brought down too since stop 55 (standing people's
  // feet in contact at 30 Hz 0.81 -> 0.57 cm, the one-hand wave, in process; "Steps over the
  // floor").
  double foot_floor_m = 0.045;
  CorrectionParams correction;
  // A One Euro filter on the window's joints before the correction (smoothing.h).
  SmoothingParams smoothing;
  // The user's height, estimated from the tracking when SessionOpen gives none.
  CalibrationParams calibration;
};

class StreamModel {
 public:
  // answer_body: the body the answers are given on (the user's SMPL-X body, fusion-serve
  // --smplx); null: `body`, the prior's. The window is always solved on the prior's body.
  StreamModel(diffusion::Prior prior, std::shared_ptr<const body::BodyModel> body,
              StreamParams params, std::shared_ptr<const body::BodyModel> answer_body = nullptr);

  const diffusion::Prior& prior() const { return prior_; }
  const body::BodyModel& body() const { return *body_; }
  const body::BodyModel& answer_body() const { return *answer_body_; }
  // Whether answers are on a body of the user's own (answer_body() is not body()).
  bool own_body() const { return answer_body_ != body_; }
  const body::TorchBody& torch_body() const { return torch_body_; }
  const StreamParams& params() const { return params_; }
  // The prior's mean pose, standing at the origin facing +z: the data's average joint rotations
  // and pelvis height. A first window holds it under the head (the rest pose's T-pose arms lie
  // far outside the training data, and the prior answers such a window with a body a metre off).
  const body::Pose& standing() const { return standing_; }
  // The same standing as the prior's normalised features, (D,): a first window's every frame.
  const at::Tensor& standing_features() const { return standing_features_; }
  // A HeightEstimator for this body and prior (calibration.h).
  HeightEstimator height_estimator() const;

 private:
  diffusion::Prior prior_;
  std::shared_ptr<const body::BodyModel> body_, answer_body_;
  body::TorchBody torch_body_;
  body::Pose standing_;
  at::Tensor standing_features_;
  float standing_head_m_ = 0;  // the head joint's height in standing()
  StreamParams params_;
};

struct Timings {
  int64_t correct_us = 0;     // the per-frame correction
  int64_t window_age_us = 0;  // since the window it started from was solved
  int64_t solve_us = 0;       // that tick's duration
  int steps = 0;              // optimiser steps in that tick
};

// The points a session can be given: head, wrists, fingertips.
inline constexpr int kNumTracked = 3 + body::kNumFingertips;

// A full body answering one tracker frame, at the user's size.
struct BodyFrame {
  int64_t time_us = 0;          // the tracker frame's
  int64_t display_time_us = 0;  // the time the body is for: the frame's display time or time_us
  body::Pose pose;              // SMPL-X parameters, world (translation at the user's size)
  std::array<Eigen::Vector3f, body::kNumKeypoints> keypoints;  // world, metres
  FixedVector<Eigen::Vector3f, kNumTracked> targets;  // tracked points given: head, wrists, tips
  Timings timings;
  float body_height_m = 0;  // the body's height it is at (Session::body_height_m())
};

// A self-contact to hold between two contact sites over [start_us, end_us], client clock.
struct TimedContact {
  int a = 0, b = 0;
  int64_t start_us = 0, end_us = 0;
};

class Session {
 public:
  // body_height_m 0: estimated from the tracking (StreamParams::calibration), or the default
  // body's height when that is off; on a body of the user's own (StreamModel::own_body()),
  // that body's height.
  Session(const StreamModel& model, float body_height_m, uint64_t seed);

  // Stores the frame and answers it. A frame older than the newest is answered but not stored
  // (the service refuses such frames before they get here: service/sessions.cc).
  BodyFrame observe(const TrackerInput& input, int64_t now_us);

  // Whether enough new frames arrived since the last tick (or there is a first window to solve).
  bool due() const;
  // Times the session re-anchored after the head jumped (StreamParams::recentre_m).
  int64_t recentres() const;
  int64_t frames_observed() const;
  // The body's height the session answers at, metres: the one it was opened with, or the
  // estimate so far.
  float body_height_m() const;
  bool height_estimated() const { return estimating_; }
  // The last solved window's world keypoints (window x 65, the user's size; empty before one)
  // and the time of its last frame: what the optimiser currently believes, for inspection.
  std::vector<std::array<Eigen::Vector3f, body::kNumKeypoints>> window_keypoints(
      int64_t* end_us) const;
  // now_us of the newest observe() (the server's clock); 0 before any.
  int64_t last_input_us() const;
  // Client time of the newest stored observation; -1 before any.
  int64_t newest_time_us() const;

  // A live action (paper, section 4, streamed): the contacts become L_contact on the window
  // frames they cover at each tick, and from action_lead_s before the first to action_tail_s
  // after the last the hands leave their tracked targets (in the window and in the per-frame
  // correction; the head stays tracked) and then ease back. Replaces an action in progress.
  void act(std::vector<TimedContact> contacts);
  // Whether `time_us` falls in the current action's span.
  bool acting(int64_t time_us) const;

 private:
  friend struct TickAccess;
  const StreamModel& model_;
  const bool estimating_;  // the height is the estimator's, not the app's
  mutable std::mutex mutex_;
  float scale_;  // the user's size over the prior's body's (the window's)
  // The same over the answer body's (scale_ itself on the prior's body).
  float answer_scale() const {
    return scale_ * model_.body().height_m() / model_.answer_body().height_m();
  }
  HeightEstimator height_;
  ObservationBuffer buffer_;  // at the user's size: each tick scales what it takes
  int64_t frames_ = 0;
  int64_t last_input_us_ = 0;
  at::Generator generator_;  // tick()'s alone: used outside the lock
  int64_t anchor_ = 0;       // re-anchors so far: a tick snapshot from before one is dropped
  int64_t recentres_ = 0;
  Eigen::Vector3f last_head_ = Eigen::Vector3f::Zero();  // the newest stored head, user size
  int64_t last_head_us_ = -1;                            // and its time; -1 before one
  struct FootState {
    bool planted = false;
    Eigen::Vector3f ankle = Eigen::Vector3f::Zero();  // where it stands (model size, world)
    Eigen::Matrix3f rotation = Eigen::Matrix3f::Identity();
    int64_t released_us = -1;  // when it was last released; -1 never
    int64_t seen_us = -1;      // the last answer it was in
    bool landing_set = false;  // a step is coming down on `landing` (x and z)
    Eigen::Vector3f landing = Eigen::Vector3f::Zero();
  };
  std::array<FootState, 2> feet_;
  PoseFilter pose_filter_;  // the window's pose as answered (StreamParams::smoothing)
  body::Pose lock_feet_locked(int64_t time_us, const body::Pose& pose);
  // The window: valid once solved.
  bool solved_ = false;
  int64_t end_us_ = 0;  // time of the window's last frame, on the client's clock (lookahead
                        // frames past the newest observation it was solved with)
  at::Tensor z_;        // (window, D) the noise that decoded the window
  // Adam's moments of z_ (StreamParams::carry_moments): (window, D), (window, D), (window, 1).
  at::Tensor adam_m_, adam_v_, adam_steps_;
  at::Tensor window_keypoints_;    // (window, 65, 3) world, model size
  at::Tensor motion_translation_;  // (window, 3) the decoded world motion
  at::Tensor motion_rotations_;    // (window, 55, 3, 3)
  at::Tensor features_;            // (window, D) the prior's normalised output for the window
  // The window's newest frames as the per-frame path answers from them (world, model size),
  // the first at answer_from_us_, one model frame apart; observe() interpolates at its time.
  struct AnswerFrame {
    Eigen::Vector3f translation;
    std::array<Eigen::Quaternionf, body::kNumJoints> rotations;
  };
  std::vector<AnswerFrame> answer_frames_;
  int64_t answer_from_us_ = 0;
  body::Pose pose_at(int64_t time_us) const;
  Timings solve_;
  int64_t solved_at_us_ = 0;
  std::array<int64_t, 2> wrist_since_us_{-1, -1};  // when each wrist was regained
  std::vector<TimedContact> action_;
  int64_t action_from_us_ = 0, action_to_us_ = -1;  // the span the hands give way in
  std::vector<SiteContact> reaching_;  // the contacts in force this frame (kept: no allocation)
  bool acting_locked(int64_t time_us) const {
    return time_us >= action_from_us_ && time_us <= action_to_us_;
  }
};

struct TickStats {
  int sessions = 0;
  int steps = 0;
  int64_t duration_us = 0;
};

// One optimiser tick over the due sessions, in one batched pass (steps optimiser steps).
TickStats tick(const StreamModel& model, std::span<Session* const> sessions, int steps,
               int64_t now_us);

// Steps per tick, adapted to the time ticks take: fewer when a tick overruns its budget (the
// time of hop frames times tick_budget), in proportion to the overrun, one more when it takes
// under half of it.
class StepController {
 public:
  explicit StepController(const StreamParams& params);
  int steps() const { return steps_; }
  void record(int64_t tick_us);

 private:
  int min_, max_, steps_;
  int64_t budget_us_;
};

}  // namespace fusion::stream
