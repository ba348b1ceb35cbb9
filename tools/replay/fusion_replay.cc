// fusion-replay: plays motion clips as live tracker streams into fusion-serve, at real-time pace,
// and measures what comes back.
//
//   fusion-replay --source PATH --endpoint URL [--subscribe URL] [--rate HZ] [--seconds S]
//                 [--sessions N] [--hands tips|joints|none] [--noise-cm X] [--split NAME]
//                 [--dropout-every S --dropout-seconds S] [--record FILE] [--token T]
//                 [--action NAME [--action-at S] [--action-send no]] --out report.json
//   fusion-replay --subscribe URL --record FILE --seconds S        (record a live stream only)
//   fusion-replay --source PATH --in-process CONFIG|default [--model FILE] [--steps N] ...
//
// PATH: a .bvh (any skeleton the data pipeline maps), an AMASS-style .npz, a prepared dataset
// folder (the windows of its --split, default test; val for choosing a design), a folder or .tar.xz
// of BVH takes (one per session, spread over them), or a recording (.fsnrec: its tracker frames are
// sent as recorded; a recording of poses becomes a clip). URL: tcp://... (ZeroMQ ROUTER) or
// ws://HOST:PORT (WebSocket).
//
// Each session runs on its own thread: it sends a frame every 1/rate s (the clip looped when it
// is shorter than --seconds), receives the answering poses, and compares each with the clip at
// the frame's time. Latency is frame sent to pose received on the same clock. --action asks the
// service, at --action-at seconds (default 1), to act out that plan of models/contact_plans; the
// report then gives the distance of its site pairs in the answered poses at the planned times
// (--action-send no measures the same without asking: the baseline).
//
// --in-process runs the sessions through the streaming solver in this process instead, with a
// fusion-serve config's "stream" settings (a design file; default: the built-in ones), one after
// another on the clip's clock, a tick of --steps steps (default max_steps) whenever a session is
// due: deterministic, as fast as the CPU allows, and it also reports each solved window's lower
// body against the capture by frame age (window_lower_by_age: whether the window converges).
#include <ATen/ATen.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <random>
#include <thread>

#include "body/kinematics.h"
#include "body/kinematics_torch.h"
#include "body/skeleton.h"
#include "core/clock.h"
#include "core/flags.h"
#include "core/rotation.h"
#include "core/strings.h"
#include "data/amass.h"
#include "data/bvh.h"
#include "data/dataset.h"
#include "data/from_motion.h"
#include "data/joint_map.h"
#include "data/motion_file.h"
#include "data/retarget.h"
#include "data/sources.h"
#include "diffusion/trainer.h"
#include "dno/contact_plan.h"
#include "motion/features.h"
#include "motion/metrics.h"
#include "protocol/record.h"
#include "service/client/client.h"
#include "service/params.h"
#include "service/sessions.h"
#include "stream/observation.h"

namespace fs = std::filesystem;
using namespace fusion;
using nlohmann::json;

namespace {

constexpr const char* kSynopsis[] = {
    "--source PATH --endpoint URL [flags] --out report.json",
    "--source PATH --in-process CONFIG|default [--model FILE] [--steps N] [flags] --out "
    "report.json",
    "--subscribe URL --record FILE --seconds S"};
constexpr Flag kFlags[] = {
    {"--source", "PATH", "a BVH take, a folder or archive of them, or a prepared dataset"},
    {"--endpoint", "URL", "fusion-serve's tcp:// ROUTER or ws:// address"},
    {"--in-process", "CONFIG|default", "stream through the solver in this process instead"},
    {"--model", "FILE", "the prior, in process (default: the shipped one)"},
    {"--steps", "N", "optimiser steps a tick, in process"},
    {"--subscribe", "URL", "also watch the poses (PUB or ws://)"},
    {"--rate", "HZ", "tracker frames a second (default 90)"},
    {"--seconds", "S", "of each session (default 10)"},
    {"--sessions", "N", "sessions at once"},
    {"--session-prefix", "P", "session ids P0, P1, ... (default: replay-N- and a random part)"},
    {"--hands", "tips|joints|none", "what of the hands is tracked"},
    {"--noise-cm", "X", "tracker noise"},
    {"--split", "NAME", "of a prepared dataset (default test)"},
    {"--dropout-every", "S", "lose the hands every S seconds..."},
    {"--dropout-seconds", "S", "...for this long"},
    {"--record", "FILE", "the first session's messages to a recording"},
    {"--token", "T", "the service's token"},
    {"--action", "NAME", "ask for this contact plan during the run"},
    {"--action-at", "S", "that many seconds in (default 1)"},
    {"--action-send", "yes|no", "no: only measure the plan's sites (the baseline)"},
    {"--scale", "S", "the person is the clip's body this many times over"},
    {"--eye-height", "M", "the same, as the eye height"},
    {"--body-height", "M", "told at SessionOpen (default: the clip's; 0: estimated)"},
    {"--look-ahead-ms", "X", "score against the clip this much after each frame"},
    {"--predict", "yes|no", "and say so in the frames (predicted_display_time_us)"},
    {"--out", "FILE", "the report (JSON)"},
};

// A clip: world keypoints of every frame at 30 fps. Streamed for longer than it lasts, it goes
// on from where it ended: each pass is the one before moved by the pelvis's turn and floor
// displacement from the first frame to the last. (Jumping back to the start, a 2.5 s run
// streamed for 6 s put the head metres back twice, which the service rightly takes for a
// recentred head and starts again: the figures measured restarts, not the stream.)
struct Clip {
  std::string name;
  std::vector<body::FkFrame> frames;
  double fps = 30;
  float pass_turn = 0;                                   // radians about +y
  Eigen::Vector3f pass_shift = Eigen::Vector3f::Zero();  // world, on the floor: x' = R x + shift
  double seconds() const { return static_cast<double>(frames.size()) / fps; }
};

// Recorded tracker frames, sent as they were.
struct Recorded {
  std::vector<std::pair<uint64_t, protocol::TrackerFrame>> frames;
};

Clip clip_of(const body::BodyModel& model, const data::Sequence& s) {
  Clip c;
  c.name = s.name;
  c.fps = s.fps;
  c.frames.resize(s.frames.size());
  for (size_t i = 0; i < s.frames.size(); ++i)
    body::forward_kinematics(model, s.frames[i], &c.frames[i]);
  if (c.frames.size() < 2) return c;
  // The pass's motion takes the first frame's pelvis (heading, floor point) to the last's.
  const body::FkFrame &first = c.frames.front(), &last = c.frames.back();
  c.pass_turn = heading_angle<float>(last.rotations[body::kPelvis]) -
                heading_angle<float>(first.rotations[body::kPelvis]);
  const auto floor_point = [](const Eigen::Vector3f& p) {
    return Eigen::Vector3f(p.x(), 0, p.z());
  };
  c.pass_shift = floor_point(last.positions[body::kPelvis]) -
                 yaw_matrix<float>(c.pass_turn) * floor_point(first.positions[body::kPelvis]);
  return c;
}

body::Pose pose_of(const protocol::PoseFrame& p) {
  body::Pose pose;
  pose.translation = p.translation;
  pose.axis_angle = protocol::joint_axis_angles(p);
  return pose;
}

// Clips (or a recording) from --source, `count` of them.
Status load_source(const std::string& path, const std::string& split_name, int count,
                   const std::shared_ptr<const body::BodyModel>& model, std::vector<Clip>* clips,
                   Recorded* recorded) {
  const std::string ext = fs::path(path).extension().string();
  if (ext == ".fsnrec") {
    FUSION_ASSIGN_OR_RETURN(const auto records, protocol::read_recording(path));
    data::Sequence poses;
    poses.name = fs::path(path).stem().string();
    for (const protocol::Record& r : records) {
      if (auto* f = std::get_if<protocol::TrackerFrame>(&r.message))
        recorded->frames.emplace_back(r.time_us, *f);
      else if (auto* p = std::get_if<protocol::PoseFrame>(&r.message))
        poses.frames.push_back(pose_of(*p));
    }
    if (!recorded->frames.empty()) return ok_status();
    if (poses.frames.size() < 2)
      return Status::error(ErrorCode::kInvalidArgument,
                           cat("'", path, "': no tracker frames or poses in the recording"));
    clips->push_back(clip_of(*model, poses));
    return ok_status();
  }
  if (ext == ".npz") {
    FUSION_ASSIGN_OR_RETURN(const data::Sequence s, data::read_amass(path));
    clips->push_back(clip_of(*model, s));
    return ok_status();
  }
  if (ext == ".bvh") {
    std::ifstream in(path, std::ios::binary);
    if (!in) return Status::error(ErrorCode::kNotFound, cat("'", path, "': cannot open"));
    const std::string text((std::istreambuf_iterator<char>(in)), {});
    FUSION_ASSIGN_OR_RETURN(const data::Sequence s, data::parse_bvh_motion(text, path, model));
    clips->push_back(clip_of(*model, s));
    return ok_status();
  }
  if (fs::exists(fs::path(path) / "dataset.json")) {
    FUSION_ASSIGN_OR_RETURN(const data::Dataset d, data::Dataset::open(path));
    FUSION_ASSIGN_OR_RETURN(const data::Dataset::Split* split, d.split(split_name));
    if (split->windows == 0)
      return Status::error(ErrorCode::kInvalidArgument,
                           cat("'", path, "': no ", split_name, " windows"));
    const body::TorchBody tbody(*model);
    for (int i = 0; i < count; ++i) {
      const int64_t w = split->windows * i / count;
      const at::Tensor f =
          at::from_blob(const_cast<float*>(d.window(*split, w)), {d.frames(), d.feature_dim()})
              .clone();
      const motion::Decoded dec = motion::decode_canonical(tbody, f);
      clips->push_back(
          clip_of(*model, data::sequence_of(dec.motion, 0, cat(split_name, " window ", w))));
    }
    return ok_status();
  }
  // A folder or archive of takes.
  static constexpr std::string_view kBvh[] = {".bvh"};
  FUSION_ASSIGN_OR_RETURN(const auto members, data::list_source_files(path, kBvh));
  const auto chosen = data::spread_evenly(members, count);
  const std::set<std::string> wanted(chosen.begin(), chosen.end());
  FUSION_RETURN_IF_ERROR(data::for_each_source_file(path, kBvh, [&](data::SourceFile&& f) {
    if (!wanted.count(f.member)) return ok_status();
    FUSION_ASSIGN_OR_RETURN(const data::Sequence s,
                            data::parse_bvh_motion(f.content, f.display, model));
    clips->push_back(clip_of(*model, s));
    return ok_status();
  }));
  if (clips->empty())
    return Status::error(ErrorCode::kInvalidArgument, cat("'", path, "': no BVH takes found"));
  return ok_status();
}

// The clip's keypoints at time t, interpolated between frames; past its end, the pass it is in
// moved on from the last (Clip).
body::FkFrame at_time(const Clip& c, double t) {
  const auto span = static_cast<double>(c.frames.size() - 1);
  const double passes = std::floor(t * c.fps / span);
  const double f = t * c.fps - passes * span;
  const auto i = std::min(static_cast<size_t>(f), c.frames.size() - 2);
  const float w = static_cast<float>(f - static_cast<double>(i));
  const body::FkFrame &a = c.frames[i], &b = c.frames[i + 1];
  // This pass's motion: the pass's one, `passes` times over.
  Eigen::Matrix3f turn = Eigen::Matrix3f::Identity();
  Eigen::Vector3f shift = Eigen::Vector3f::Zero();
  for (int k = 0; k < static_cast<int>(passes); ++k) {
    shift = yaw_matrix<float>(c.pass_turn) * shift + c.pass_shift;
    turn = yaw_matrix<float>(c.pass_turn) * turn;
  }
  body::FkFrame out;
  for (int k = 0; k < body::kNumKeypoints; ++k) {
    out.positions[k] = turn * ((1 - w) * a.positions[k] + w * b.positions[k]) + shift;
    out.rotations[k] = turn * Eigen::Quaternionf(a.rotations[k])
                                  .slerp(w, Eigen::Quaternionf(b.rotations[k]))
                                  .toRotationMatrix();
  }
  return out;
}

struct Options {
  std::string endpoint, token, record;
  double rate = 90, seconds = 10, noise_m = 0, dropout_every = 0, dropout_seconds = 0;
  uint32_t hand_parts = protocol::kFingertipParts;
  const dno::ContactPlan* action = nullptr;  // asked for at action_at_s
  double action_at_s = 1;
  bool send_action = true;  // false: only measure the plan's sites (the baseline)
  float scale = 1;          // the person is the clip's body this many times over
  // Told at SessionOpen: by default the clip's own body's (the scaled default body's), so that
  // the streaming figures measure the solver; 0: the service estimates it.
  float body_height_m = 0;
  int sessions = 1;
  std::string session_prefix;  // empty: ids of their own each run
  double noise_cm = 0;
  std::string hands = "tips";
  // Each answer is scored against the clip this much after its tracker frame (the display
  // time), and with `predict` the frames say so (predicted_display_time_us).
  double look_ahead_s = 0;
  bool predict = true;
};

// The default body's eye height standing at rest (the eyes' midpoint over its lowest point).
float eye_height_m(const body::BodyModel& model) {
  const auto& rest = model.rest_positions();
  const float lowest = rest[body::kPelvis].y() - model.pelvis_height_m();
  return 0.5f * (rest[body::kLeftEye].y() + rest[body::kRightEye].y()) - lowest;
}

// The clip's keypoints at time t at the person's size (--scale).
body::FkFrame truth_at(const Clip& c, double t, const Options& o) {
  body::FkFrame fk = at_time(c, t);
  for (Eigen::Vector3f& p : fk.positions) p *= o.scale;
  return fk;
}

// The clip at time t as the trackers see it: the keypoints with --noise-cm on the tracked ones,
// and the parts sent (only the head during a --dropout-every span).
uint32_t tracked_at(const Clip& clip, double t, const Options& o, std::mt19937& rng,
                    std::normal_distribution<float>& noise, body::FkFrame* fk) {
  *fk = at_time(clip, t);
  if (o.noise_m > 0)
    for (int k = 0; k < body::kNumKeypoints; ++k)
      if (k == body::kHead || k == body::kLeftWrist || k == body::kRightWrist ||
          k >= body::kNumJoints)
        fk->positions[k] += Eigen::Vector3f(noise(rng), noise(rng), noise(rng));
  if (o.dropout_every > 0 && std::fmod(t, o.dropout_every) > o.dropout_every - o.dropout_seconds)
    return protocol::kHead;
  return protocol::kHead | protocol::kLeftWrist | protocol::kRightWrist | o.hand_parts;
}

// The distance of two contact sites in a pose, metres.
double site_distance(const body::BodyModel& model, const protocol::PoseFrame& p, int a, int b) {
  body::Pose pose;
  pose.translation = p.translation;
  pose.axis_angle = protocol::joint_axis_angles(p);
  body::FkFrame fk;
  body::forward_kinematics(model, pose, &fk);
  auto at = [&](int site) {
    const body::ContactSite& s = model.contact_sites()[static_cast<size_t>(site)];
    return Eigen::Vector3f(fk.positions[s.joint] + fk.rotations[s.joint] * s.offset);
  };
  return static_cast<double>((at(a) - at(b)).norm());
}

// The value of rank p (0: the least, 1: the greatest) in v, the nearest one; 0 when v is empty.
double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(std::min<double>(v.size() - 1, p * (v.size() - 1) + 0.5))];
}

// What one session measured.
struct SessionReport {
  std::string session;
  int64_t sent = 0, received = 0, errors = 0, reopened = 0;
  int64_t tried = 0;  // frames the app made, sent or not (a send fails while reconnecting)
  // The longest time between two answers, and the longest from the last answer of a solved
  // window to the next after the session came back cold (a restart or a move), ms; -1: never.
  double max_gap_ms = 0, rewarm_ms = -1;
  std::vector<double> latency_ms;
  double tracked_sum = 0, mpjpe_sum = 0, lower_sum = 0, head_wrists_sum = 0, tips_sum = 0;
  double rest_lower_sum = 0;  // the same for legs standing at rest under the head
  double body_sum = 0;        // the 22 body joints
  // Where the legs' error is: their shape (each pose's pelvis at the capture's), the standing
  // legs' the same way, and the pelvis's own distance (how far the correction placed the root),
  // of it the height alone, and its signed offset along the true head's heading and to its left
  // (whether the answered body leans or stands off one way).
  double lower_relative_sum = 0, rest_lower_relative_sum = 0, pelvis_sum = 0;
  double pelvis_height_sum = 0, pelvis_forward_sum = 0, pelvis_left_sum = 0;
  double lean_sum = 0, capture_lean_sum = 0;  // the head ahead of the pelvis, along the heading
  // The pelvis ahead of the ankles' midpoint, along the heading: where the body stands over
  // its feet (a standing person's balance).
  double over_feet_sum = 0, capture_over_feet_sum = 0;
  int64_t tracked_n = 0, compared = 0, tips_n = 0;
  // The answered stream and the capture at the same times, in the order answered: for the
  // figures of the motion as a whole (skating, foot contact, jitter).
  std::vector<body::Keypoints> answered, captured;
  std::vector<double> contact_m;      // per answered pose at a planned contact time
  std::vector<double> window_age_ms;  // how old the window each pose came from was
  std::vector<double> steps;  // optimiser steps of the tick each warm pose's window came from
  std::vector<std::pair<double, float>> heights;  // (clip time, the body height it answered at)
  // In process: each solved window's lower body against the capture, by the frame's age in the
  // window (0 the newest), and the standing legs' at the same frames.
  struct AgeSums {
    double lower = 0, standing = 0, head = 0, relative = 0, standing_relative = 0;  // metres
    int64_t n = 0;
    void add(const AgeSums& a) {
      lower += a.lower, standing += a.standing, head += a.head, relative += a.relative;
      standing_relative += a.standing_relative, n += a.n;
    }
  };
  std::vector<AgeSums> ages;
  std::string error;
  bool refused = false;      // the service answered the open with a refusal
  bool unanswered = false;   // no session: the service did not answer, or could not be reached
  double height_step_m = 0;  // the largest change of the body height from one answer to the next

  // Adds another session's figures (its answered stream stays its own: stream_quality()).
  void merge(const SessionReport& r) {
    sent += r.sent, received += r.received, errors += r.errors, reopened += r.reopened;
    tried += r.tried;
    max_gap_ms = std::max(max_gap_ms, r.max_gap_ms), rewarm_ms = std::max(rewarm_ms, r.rewarm_ms);
    latency_ms.insert(latency_ms.end(), r.latency_ms.begin(), r.latency_ms.end());
    window_age_ms.insert(window_age_ms.end(), r.window_age_ms.begin(), r.window_age_ms.end());
    steps.insert(steps.end(), r.steps.begin(), r.steps.end());
    heights.insert(heights.end(), r.heights.begin(), r.heights.end());
    height_step_m = std::max(height_step_m, r.height_step_m);
    for (size_t k = 1; k < r.heights.size(); ++k)
      height_step_m =
          std::max(height_step_m,
                   static_cast<double>(std::abs(r.heights[k].second - r.heights[k - 1].second)));
    tracked_sum += r.tracked_sum, tracked_n += r.tracked_n, mpjpe_sum += r.mpjpe_sum;
    head_wrists_sum += r.head_wrists_sum, tips_sum += r.tips_sum, tips_n += r.tips_n;
    lower_sum += r.lower_sum, rest_lower_sum += r.rest_lower_sum, body_sum += r.body_sum;
    lower_relative_sum += r.lower_relative_sum;
    rest_lower_relative_sum += r.rest_lower_relative_sum, pelvis_sum += r.pelvis_sum;
    pelvis_height_sum += r.pelvis_height_sum;
    pelvis_forward_sum += r.pelvis_forward_sum, pelvis_left_sum += r.pelvis_left_sum;
    lean_sum += r.lean_sum, capture_lean_sum += r.capture_lean_sum;
    over_feet_sum += r.over_feet_sum, capture_over_feet_sum += r.capture_over_feet_sum;
    compared += r.compared;
    if (ages.size() < r.ages.size()) ages.resize(r.ages.size());
    for (size_t k = 0; k < r.ages.size(); ++k) ages[k].add(r.ages[k]);
    if (error.empty()) error = r.error;
  }

  // This session's own figures: its entry in the report's "per_session".
  json to_json() const {
    return {{"session", session},
            {"tried", tried},
            {"answered", received},
            {"unanswered", tried - received},
            {"errors", errors},
            {"reopened", reopened},
            {"max_gap_ms", max_gap_ms},
            {"rewarm_ms", rewarm_ms},
            {"latency_ms_p99", percentile(latency_ms, 0.99)},
            {"refused", refused},
            {"first_error", error}};
  }
};

constexpr int kNumBodyJoints = 22;  // SMPL-X joints 0-21: the sparse-VR papers' MPJPE

constexpr int kLower[] = {body::kLeftHip,   body::kRightHip,   body::kLeftKnee, body::kRightKnee,
                          body::kLeftAnkle, body::kRightAnkle, body::kLeftFoot, body::kRightFoot};

// The baseline: the rest pose standing under the true head, facing its heading.
// scale: the person's size over the body's (truth is at the person's).
body::FkFrame standing_under(const body::BodyModel& model, const body::FkFrame& truth,
                             float scale = 1) {
  body::Pose rest = body::Pose::rest();
  const float yaw = heading_angle<float>(truth.rotations[body::kHead]);
  rest.axis_angle[0] = matrix_to_axis_angle<float>(yaw_matrix<float>(yaw));
  const Eigen::Vector3f head = truth.positions[body::kHead] / scale;
  rest.translation = Eigen::Vector3f(head.x(), model.pelvis_height_m(), head.z()) -
                     model.rest_positions()[body::kPelvis];
  body::FkFrame standing;
  body::forward_kinematics(model, rest, &standing);
  const Eigen::Vector3f offset = head - standing.positions[body::kHead];
  for (Eigen::Vector3f& p : standing.positions)
    p = scale * (p + Eigen::Vector3f(offset.x(), 0, offset.z()));
  return standing;
}

// Mean distance over the eight lower-body joints, metres; relative: each pose's pelvis at the
// origin (the legs' shape alone).
double lower_error(const body::Keypoints& a, const body::Keypoints& b, bool relative = false) {
  const Eigen::Vector3f offset =
      relative ? Eigen::Vector3f(a[body::kPelvis] - b[body::kPelvis]) : Eigen::Vector3f::Zero();
  double sum = 0;
  for (int k : kLower) sum += static_cast<double>((a[k] - b[k] - offset).norm());
  return sum / std::size(kLower);
}

// One answered pose against the capture at its time.
void score(const body::BodyModel& model, const Options& o, const body::Keypoints& answer,
           const body::FkFrame& truth, SessionReport* report) {
  const auto err = [&](int k) {
    return static_cast<double>((answer[k] - truth.positions[k]).norm());
  };
  for (int k : {body::kHead, body::kLeftWrist, body::kRightWrist}) {
    report->tracked_sum += err(k);
    report->head_wrists_sum += err(k) / 3;
    ++report->tracked_n;
  }
  if (o.hand_parts != 0) {
    for (int k = body::kNumJoints; k < body::kNumKeypoints; ++k) {
      report->tracked_sum += err(k);
      report->tips_sum += err(k);
      ++report->tracked_n;
      ++report->tips_n;
    }
  }
  double all = 0, body_joints = 0;
  for (int k = 0; k < body::kNumJoints; ++k) all += err(k);
  for (int k = 0; k < kNumBodyJoints; ++k) body_joints += err(k);
  report->answered.push_back(answer);
  report->captured.push_back(truth.positions);
  const body::FkFrame standing = standing_under(model, truth, o.scale);
  report->rest_lower_sum += lower_error(standing.positions, truth.positions);
  report->rest_lower_relative_sum += lower_error(standing.positions, truth.positions, true);
  report->mpjpe_sum += all / body::kNumJoints;
  report->body_sum += body_joints / kNumBodyJoints;
  report->lower_sum += lower_error(answer, truth.positions);
  report->lower_relative_sum += lower_error(answer, truth.positions, true);
  report->pelvis_sum += err(body::kPelvis);
  report->pelvis_height_sum +=
      std::abs(static_cast<double>(answer[body::kPelvis].y() - truth.positions[body::kPelvis].y()));
  const Eigen::Matrix3f heading =
      yaw_matrix<float>(heading_angle<float>(truth.rotations[body::kHead]));
  const Eigen::Vector3f off = answer[body::kPelvis] - truth.positions[body::kPelvis];
  report->pelvis_forward_sum += static_cast<double>(off.dot(heading.col(2)));
  report->pelvis_left_sum += static_cast<double>(off.dot(heading.col(0)));
  report->lean_sum +=
      static_cast<double>((answer[body::kHead] - answer[body::kPelvis]).dot(heading.col(2)));
  report->capture_lean_sum += static_cast<double>(
      (truth.positions[body::kHead] - truth.positions[body::kPelvis]).dot(heading.col(2)));
  const auto over_feet = [&](const body::Keypoints& k) {
    const Eigen::Vector3f feet = 0.5f * (k[body::kLeftAnkle] + k[body::kRightAnkle]);
    return static_cast<double>((k[body::kPelvis] - feet).dot(heading.col(2)));
  };
  report->over_feet_sum += over_feet(answer);
  report->capture_over_feet_sum += over_feet(truth.positions);
  ++report->compared;
}

// The jitter by part of the body, for where it comes from: SMPL-X joints.
struct JitterPart {
  const char* name;
  std::vector<int64_t> joints;
};
inline constexpr size_t kJitterParts = 4;
const std::array<JitterPart, kJitterParts>& jitter_parts() {
  using namespace body;
  static const std::array<JitterPart, kJitterParts> kParts = {{
      {"legs",
       {kLeftHip, kRightHip, kLeftKnee, kRightKnee, kLeftAnkle, kRightAnkle, kLeftFoot,
        kRightFoot}},
      {"trunk", {kPelvis, kSpine1, kSpine2, kSpine3, kNeck, kHead}},
      {"arms",
       {kLeftCollar, kRightCollar, kLeftShoulder, kRightShoulder, kLeftElbow, kRightElbow,
        kLeftWrist, kRightWrist}},
      {"fingers",
       [] {
         std::vector<int64_t> f;
         for (int j = kLeftIndex1; j < kNumJoints; ++j) f.push_back(j);
         return f;
       }()},
  }};
  return kParts;
}

// An answered foot this far above the capture's while the capture's is down is stepping.
constexpr double kLiftedM = 0.03;

// The motion as a whole, for the answered stream and for the capture at the same times:
// skating (DESIGN.md's definition), jitter (mean jerk of the 55 joints, on every answer nearest
// the model's 30 fps: at the sending rate the capture itself, interpolated linearly between its
// frames, has jerk spikes at every frame), and how far the
// answered feet (joints 10, 11) are from the capture's height while the capture's foot is in
// contact (below 8 cm and slower than 0.3 m/s, the training data's contact rule).
// The jitter also by part of the body (jitter_parts), the answers' and the capture's.
struct StreamQuality {
  double skating = 0, capture_skating = 0, jitter = 0, capture_jitter = 0;
  std::array<double, kJitterParts> part_jitter{}, capture_part_jitter{};
  double contact_height_sum_m = 0, contact_height_signed_sum_m = 0;
  double capture_contact_height_sum_m = 0;  // the capture's own feet there
  int64_t frames = 0, contact_frames = 0;
  int64_t lifted_frames = 0;  // of those, the answered foot over kLiftedM above the capture's

  void merge(const StreamQuality& q) {
    const auto weighted = [&](double a, double b) {
      return frames + q.frames > 0
                 ? (a * static_cast<double>(frames) + b * static_cast<double>(q.frames)) /
                       static_cast<double>(frames + q.frames)
                 : 0.0;
    };
    skating = weighted(skating, q.skating);
    capture_skating = weighted(capture_skating, q.capture_skating);
    jitter = weighted(jitter, q.jitter);
    capture_jitter = weighted(capture_jitter, q.capture_jitter);
    for (size_t i = 0; i < kJitterParts; ++i) {
      part_jitter[i] = weighted(part_jitter[i], q.part_jitter[i]);
      capture_part_jitter[i] = weighted(capture_part_jitter[i], q.capture_part_jitter[i]);
    }
    contact_height_sum_m += q.contact_height_sum_m;
    contact_height_signed_sum_m += q.contact_height_signed_sum_m;
    capture_contact_height_sum_m += q.capture_contact_height_sum_m;
    lifted_frames += q.lifted_frames;
    frames += q.frames;
    contact_frames += q.contact_frames;
  }
};

StreamQuality stream_quality(const std::vector<body::Keypoints>& answered,
                             const std::vector<body::Keypoints>& captured, double rate) {
  StreamQuality q;
  const auto n = static_cast<int64_t>(answered.size());
  if (n < 6) return q;
  const at::Tensor mine = body::keypoint_tensor(answered), theirs = body::keypoint_tensor(captured);
  q.frames = n;
  q.skating = motion::skating_ratio(mine, rate);
  q.capture_skating = motion::skating_ratio(theirs, rate);
  const int64_t every = std::max<int64_t>(1, std::llround(rate / 30));
  const double jitter_fps = rate / static_cast<double>(every);
  const auto sampled = [&](const at::Tensor& t) {
    return t.slice(0, 0, n, every).slice(1, 0, body::kNumJoints);
  };
  const at::Tensor my_joints = sampled(mine), their_joints = sampled(theirs);
  q.jitter = motion::jitter(my_joints, jitter_fps);
  q.capture_jitter = motion::jitter(their_joints, jitter_fps);
  for (size_t i = 0; i < kJitterParts; ++i) {
    const at::Tensor index = at::tensor(jitter_parts()[i].joints);
    q.part_jitter[i] = motion::jitter(my_joints.index_select(1, index), jitter_fps);
    q.capture_part_jitter[i] = motion::jitter(their_joints.index_select(1, index), jitter_fps);
  }
  for (size_t i = 1; i < answered.size(); ++i) {
    for (int foot : {body::kLeftFoot, body::kRightFoot}) {
      const Eigen::Vector3f& c = captured[i][foot];
      const double speed = static_cast<double>((c - captured[i - 1][foot]).norm()) * rate;
      if (c.y() >= 0.08f || speed >= 0.3) continue;
      const double above_m = static_cast<double>(answered[i][foot].y() - c.y());
      q.contact_height_sum_m += std::abs(above_m);
      q.contact_height_signed_sum_m += above_m;
      q.capture_contact_height_sum_m += static_cast<double>(c.y());
      if (above_m > kLiftedM) ++q.lifted_frames;
      ++q.contact_frames;
    }
  }
  return q;
}

// One session over the network: a frame every 1/rate s (or the recording's frames at their
// recorded times), and each answer measured into the report as it comes. One thread runs a
// session; of what it is given only the recorder is shared, behind record_mutex.
class ReplaySession {
 public:
  // clip: null when replaying a recording. recorder: null, or where the first session's messages
  // go. All of them outlive the session.
  ReplaySession(int index, const Clip* clip, const Recorded* recorded, const Options& o,
                const body::BodyModel& model, protocol::RecordWriter* recorder,
                std::mutex* record_mutex, SessionReport* report)
      : index_(index),
        clip_(clip),
        recorded_(recorded),
        o_(o),
        model_(model),
        recorder_(recorder),
        record_mutex_(record_mutex),
        report_(report),
        rng_(static_cast<uint32_t>(1234 + index)),
        noise_(0.0f, static_cast<float>(o.noise_m)) {}

  // Runs the session to its end. A session the service refuses or does not answer is the
  // report's (refused or unanswered, and error), for the caller to count, not a failure here.
  void run() {
    if (!connect()) return;
    send_all();
    drain();
    report_->reopened = client_->reopened();
    report_->session = client_->session();
  }

 private:
  struct Sent {
    int64_t at_us;     // steady clock
    double clip_time;  // the clip's time its answer is scored at, s
  };

  // Opens the session; false, with the report's error and refused or unanswered set, when the
  // service refuses it or does not answer.
  bool connect() {
    client::ClientOptions co;
    co.endpoint = o_.endpoint;
    co.token = o_.token;
    co.client_name = cat("fusion-replay ", index_);
    co.session = o_.session_prefix.empty() ? cat("replay-", index_, "-", steady_now_us() % 1000000)
                                           : cat(o_.session_prefix, index_);
    co.inputs = protocol::kHead | protocol::kLeftWrist | protocol::kRightWrist | o_.hand_parts;
    co.body_height_m = o_.body_height_m;
    Result<std::unique_ptr<client::Client>> connected = client::Client::connect(co);
    if (!connected.ok()) {
      report_->error = connected.status().message();
      if (connected.status().code() == ErrorCode::kFailedPrecondition)
        report_->refused = true;
      else
        report_->unanswered = true;
      return false;
    }
    client_ = std::move(connected).value();
    return true;
  }

  // Every frame at its time, taking the answers that come before it.
  void send_all() {
    const int64_t start_us = steady_now_us();
    const int64_t total = replaying() ? static_cast<int64_t>(recorded_->frames.size())
                                      : static_cast<int64_t>(o_.seconds * o_.rate);
    for (int64_t i = 0; i < total; ++i) {
      const double clip_time = replaying() ? 0 : static_cast<double>(i) / o_.rate;
      receive_until(start_us + due_after_us(i, clip_time));
      send(next_frame(i, clip_time), clip_time);
    }
  }

  // A recording's frames are sent as they were; otherwise each is made from the clip.
  bool replaying() const { return recorded_ != nullptr && !recorded_->frames.empty(); }

  // How long after the first frame frame i is due, µs: as recorded, or at --rate.
  int64_t due_after_us(int64_t i, double clip_time) const {
    if (!replaying()) return static_cast<int64_t>(clip_time * 1e6);
    const auto& frames = recorded_->frames;
    return static_cast<int64_t>(frames[static_cast<size_t>(i)].first - frames[0].first);
  }

  // Frame i, stamped now: the recorded one, or the clip at clip_time as the trackers see it.
  protocol::TrackerFrame next_frame(int64_t i, double clip_time) {
    if (replaying()) {
      protocol::TrackerFrame frame = recorded_->frames[static_cast<size_t>(i)].second;
      frame.sequence = static_cast<uint32_t>(i);
      frame.timestamp_us = static_cast<uint64_t>(tracker_now_us());
      return frame;
    }
    body::FkFrame fk;
    const uint32_t parts = tracked_at(*clip_, clip_time, o_, rng_, noise_, &fk);
    protocol::TrackerFrame frame =
        service::to_frame(stream::tracker_input(model_, fk, parts, tracker_now_us(), o_.scale),
                          static_cast<uint32_t>(i));
    if (o_.predict && o_.look_ahead_s > 0)
      frame.predicted_display_time_us =
          frame.timestamp_us + static_cast<uint64_t>(std::llround(o_.look_ahead_s * 1e6));
    return frame;
  }

  // The service ignores a frame not after the session's newest, and frames sent back to back
  // (catching up after a stall) can read the same microsecond: the tracker clock never repeats.
  int64_t tracker_now_us() {
    last_stamp_us_ = std::max(steady_now_us(), last_stamp_us_ + 1);
    return last_stamp_us_;
  }

  // A frame goes in flight before it is sent: a failed send is an unanswered frame.
  void send(const protocol::TrackerFrame& frame, double clip_time) {
    in_flight_[frame.sequence] = {steady_now_us(), clip_time + o_.look_ahead_s};
    ask_for_action(frame, clip_time);
    ++report_->tried;
    if (client_->send(frame).ok()) {
      ++report_->sent;
      record(frame);
    }
  }

  // --action with the first frame at or after --action-at; asked again with the next frame
  // when asking fails.
  void ask_for_action(const protocol::TrackerFrame& frame, double clip_time) {
    if (o_.action != nullptr && action_us_ < 0 && clip_time >= o_.action_at_s) {
      action_us_ = static_cast<int64_t>(frame.timestamp_us);
      if (o_.send_action && !client_->act(o_.action->name).ok()) action_us_ = -1;
    }
  }

  // Only the first session is recorded: the recording is one session's stream.
  void record(const protocol::Message& m) {
    if (recorder_ == nullptr || index_ != 0) return;
    std::lock_guard lock(*record_mutex_);
    (void)recorder_->write(static_cast<uint64_t>(steady_now_us()), m);
  }

  void receive_until(int64_t due_us) {
    for (int64_t left = due_us - steady_now_us(); left > 0; left = due_us - steady_now_us())
      if (auto m = client_->receive(static_cast<int>(std::max<int64_t>(1, left / 1000)))) take(*m);
  }

  // The last answers: up to 1 s for the frames still in flight.
  void drain() {
    const int64_t until_us = steady_now_us() + 1'000'000;
    while (!in_flight_.empty() && steady_now_us() < until_us)
      if (auto m = client_->receive(50)) take(*m);
  }

  // Errors are counted; every pose is recorded and timed, and one answering a frame still in
  // flight is measured.
  void take(const protocol::Message& m) {
    if (const auto* e = std::get_if<protocol::ErrorMessage>(&m)) {
      count_error(*e);
      return;
    }
    const auto* pose = std::get_if<protocol::PoseFrame>(&m);
    if (pose == nullptr) return;
    const int64_t t_us = steady_now_us();
    record(m);
    time_gaps(*pose, t_us);
    const auto it = in_flight_.find(pose->sequence);
    if (it == in_flight_.end()) return;
    ++report_->received;
    time_latency(*pose, it->second.at_us, t_us);
    measure_contacts(*pose);
    score_against_clip(*pose, it->second.clip_time);
    in_flight_.erase(it);
  }

  void count_error(const protocol::ErrorMessage& e) {
    ++report_->errors;
    if (report_->error.empty()) report_->error = e.text;
  }

  // The longest time between answers, and the longest from a warm answer to the next one after
  // the session came back cold (a restart, a move).
  void time_gaps(const protocol::PoseFrame& pose, int64_t t_us) {
    if (last_answer_us_ > 0)
      report_->max_gap_ms =
          std::max(report_->max_gap_ms, static_cast<double>(t_us - last_answer_us_) * 1e-3);
    last_answer_us_ = t_us;
    if (pose.timings.steps == 0 && last_warm_us_ > 0) cold_again_ = true;
    if (pose.timings.steps > 0) {
      if (cold_again_)
        report_->rewarm_ms =
            std::max(report_->rewarm_ms, static_cast<double>(t_us - last_warm_us_) * 1e-3);
      cold_again_ = false;
      last_warm_us_ = t_us;
    }
  }

  void time_latency(const protocol::PoseFrame& pose, int64_t sent_us, int64_t t_us) {
    report_->latency_ms.push_back(static_cast<double>(t_us - sent_us) * 1e-3);
    report_->window_age_ms.push_back(static_cast<double>(pose.timings.window_age_us) * 1e-3);
    if (pose.timings.steps > 0) report_->steps.push_back(pose.timings.steps);
  }

  // The plan's site pairs, in a pose at one of its contact times.
  void measure_contacts(const protocol::PoseFrame& pose) {
    if (o_.action == nullptr || action_us_ < 0) return;
    const double since =
        static_cast<double>(static_cast<int64_t>(pose.timestamp_us) - action_us_) * 1e-6;
    for (const dno::PlannedContact& pc : o_.action->contacts)
      if (since >= pc.start_s && since <= pc.end_s)
        report_->contact_m.push_back(
            site_distance(model_, pose, model_.find_site(pc.a), model_.find_site(pc.b)));
  }

  // Only a pose of every keypoint can be scored, and only against a clip (not a recording).
  void score_against_clip(const protocol::PoseFrame& pose, double clip_time) {
    if (clip_ == nullptr || pose.joints.size() != static_cast<size_t>(body::kNumKeypoints)) return;
    body::Keypoints answer;
    std::copy(pose.joints.begin(), pose.joints.end(), answer.begin());
    score(model_, o_, answer, truth_at(*clip_, clip_time, o_), report_);
    report_->heights.emplace_back(clip_time, pose.body_height_m);
  }

  // What the session is given.
  const int index_;
  const Clip* clip_;
  const Recorded* recorded_;
  const Options& o_;
  const body::BodyModel& model_;
  protocol::RecordWriter* recorder_;
  std::mutex* record_mutex_;
  SessionReport* report_;

  // What it owns and keeps between frames.
  std::unique_ptr<client::Client> client_;
  std::mt19937 rng_;                       // the tracker noise's, seeded per session
  std::normal_distribution<float> noise_;  // --noise-cm, metres
  std::map<uint32_t, Sent> in_flight_;     // by frame sequence
  int64_t action_us_ = -1;                 // the tracker time the action was asked at
  int64_t last_stamp_us_ = 0;
  int64_t last_answer_us_ = 0, last_warm_us_ = 0;
  bool cold_again_ = false;  // answered from no solved window after answers from one
};

void run_session(int index, const Clip* clip, const Recorded* recorded, const Options& o,
                 const body::BodyModel& model, protocol::RecordWriter* recorder,
                 std::mutex* record_mutex, SessionReport* report) {
  ReplaySession(index, clip, recorded, o, model, recorder, record_mutex, report).run();
}

// The same stream through a stream::Session in this process, on the clip's clock: a tick runs
// whenever the session is due, with `steps` optimiser steps, and its window answers from the
// next frame on (as if a tick took no time; the service's answers wait for the tick). No
// sockets, no scheduler: the same run gives the same figures, for comparing designs.
void run_in_process(const Clip& clip, const Options& o, const stream::StreamModel& stream_model,
                    int steps, SessionReport* report) {
  const body::BodyModel& model = stream_model.body();
  stream::Session session(stream_model, o.body_height_m, 1234);
  std::mt19937 rng(1234);
  std::normal_distribution<float> noise(0.0f, static_cast<float>(o.noise_m));
  const int64_t start_us = 1'000'000;
  const auto total = static_cast<int64_t>(o.seconds * o.rate);
  for (int64_t i = 0; i < total; ++i) {
    const double clip_time = static_cast<double>(i) / o.rate;
    const int64_t t_us = start_us + static_cast<int64_t>(clip_time * 1e6);
    body::FkFrame fk;
    const uint32_t parts = tracked_at(clip, clip_time, o, rng, noise, &fk);
    const body::FkFrame truth = truth_at(clip, clip_time + o.look_ahead_s, o);
    stream::TrackerInput input = stream::tracker_input(model, fk, parts, t_us, o.scale);
    if (o.predict && o.look_ahead_s > 0)
      input.display_time_us = t_us + static_cast<int64_t>(std::llround(o.look_ahead_s * 1e6));
    const stream::BodyFrame answer = session.observe(input, t_us);
    report->heights.emplace_back(clip_time, answer.body_height_m);
    ++report->tried;
    ++report->sent;
    ++report->received;
    report->window_age_ms.push_back(static_cast<double>(answer.timings.window_age_us) * 1e-3);
    if (answer.timings.steps > 0) report->steps.push_back(answer.timings.steps);
    score(model, o, answer.keypoints, truth, report);
    if (!session.due()) continue;
    stream::Session* batch[] = {&session};
    const stream::TickStats tick = stream::tick(stream_model, batch, steps, t_us);
    report->latency_ms.push_back(static_cast<double>(tick.duration_us) * 1e-3);
    int64_t end_us = 0;
    const auto window = session.window_keypoints(&end_us);
    const auto n = static_cast<int64_t>(window.size());
    if (report->ages.size() < window.size()) report->ages.resize(window.size());
    for (int64_t age = 0; age < n; ++age) {
      const double at_s =
          static_cast<double>(end_us - start_us) * 1e-6 - static_cast<double>(age) / 30.0;
      if (at_s < 0 || at_s > clip_time) continue;
      const body::FkFrame then = truth_at(clip, at_s, o);
      const body::FkFrame standing = standing_under(model, then, o.scale);
      const auto& frame = window[static_cast<size_t>(n - 1 - age)];
      SessionReport::AgeSums& sums = report->ages[static_cast<size_t>(age)];
      sums.lower += lower_error(frame, then.positions);
      sums.standing += lower_error(standing.positions, then.positions);
      sums.relative += lower_error(frame, then.positions, true);
      sums.standing_relative += lower_error(standing.positions, then.positions, true);
      sums.head += static_cast<double>((frame[body::kHead] - then.positions[body::kHead]).norm());
      ++sums.n;
    }
  }
}

// The figures of the sessions merged into `all` (and their stream's quality), as the report's
// JSON fields.
json figures(const SessionReport& all, const StreamQuality& quality, const Options& o,
             const body::BodyModel& model) {
  json report;
  report["frames_tried"] = all.tried;
  report["unanswered"] = all.tried - all.received;
  report["max_gap_ms"] = all.max_gap_ms;
  report["rewarm_ms"] = all.rewarm_ms;
  report["frames_sent"] = all.sent;
  report["poses_received"] = all.received;
  report["dropped"] = all.sent - all.received;
  report["errors"] = all.errors;
  report["reopened"] = all.reopened;
  if (!all.error.empty()) report["first_error"] = all.error;
  report["latency_ms_p50"] = percentile(all.latency_ms, 0.50);
  report["latency_ms_p95"] = percentile(all.latency_ms, 0.95);
  report["latency_ms_p99"] = percentile(all.latency_ms, 0.99);
  report["latency_ms_max"] = percentile(all.latency_ms, 1.0);
  report["window_age_ms_p50"] = percentile(all.window_age_ms, 0.50);
  report["window_age_ms_p99"] = percentile(all.window_age_ms, 0.99);
  // Through the service the scheduler adapts the steps to the tick budget (StepController).
  report["steps_p10"] = percentile(all.steps, 0.10);
  report["steps_p50"] = percentile(all.steps, 0.50);
  const auto mean_cm = [](double sum, int64_t n) { return n > 0 ? 100 * sum / n : 0.0; };
  report["tracked_error_cm"] = mean_cm(all.tracked_sum, all.tracked_n);
  report["head_wrists_error_cm"] = mean_cm(all.head_wrists_sum, all.compared);
  report["fingertip_error_cm"] = mean_cm(all.tips_sum, all.tips_n);
  report["mpjpe_cm"] = mean_cm(all.mpjpe_sum, all.compared);
  report["mpjpe_lower_cm"] = mean_cm(all.lower_sum, all.compared);
  report["mpjpe_lower_standing_cm"] = mean_cm(all.rest_lower_sum, all.compared);
  report["mpjpe_lower_relative_cm"] = mean_cm(all.lower_relative_sum, all.compared);
  report["mpjpe_lower_standing_relative_cm"] = mean_cm(all.rest_lower_relative_sum, all.compared);
  report["pelvis_error_cm"] = mean_cm(all.pelvis_sum, all.compared);
  report["pelvis_height_error_cm"] = mean_cm(all.pelvis_height_sum, all.compared);
  report["pelvis_forward_bias_cm"] = mean_cm(all.pelvis_forward_sum, all.compared);
  report["pelvis_left_bias_cm"] = mean_cm(all.pelvis_left_sum, all.compared);
  report["lean_cm"] = mean_cm(all.lean_sum, all.compared);
  report["capture_lean_cm"] = mean_cm(all.capture_lean_sum, all.compared);
  report["pelvis_over_feet_cm"] = mean_cm(all.over_feet_sum, all.compared);
  report["capture_pelvis_over_feet_cm"] = mean_cm(all.capture_over_feet_sum, all.compared);
  report["mpjpe_body_cm"] = mean_cm(all.body_sum, all.compared);
  report["skating_ratio"] = quality.skating;
  report["capture_skating_ratio"] = quality.capture_skating;
  report["jitter"] = quality.jitter;
  report["capture_jitter"] = quality.capture_jitter;
  for (size_t i = 0; i < kJitterParts; ++i) {
    report["jitter_by_part"][jitter_parts()[i].name] = quality.part_jitter[i];
    report["capture_jitter_by_part"][jitter_parts()[i].name] = quality.capture_part_jitter[i];
  }
  report["foot_contact_height_error_cm"] =
      mean_cm(quality.contact_height_sum_m, quality.contact_frames);
  // Its sign: positive where the answered feet are above the capture's on average.
  report["foot_contact_height_bias_cm"] =
      mean_cm(quality.contact_height_signed_sum_m, quality.contact_frames);
  // The capture's feet's own height there, and the share of those frames where the answered foot
  // is still up (over 3 cm above the capture's: stepping early or late, not planted too high).
  report["foot_contact_capture_height_cm"] =
      mean_cm(quality.capture_contact_height_sum_m, quality.contact_frames);
  report["foot_contact_lifted_pct"] =  // mean_cm's 100 x the share is the percentage
      mean_cm(static_cast<double>(quality.lifted_frames), quality.contact_frames);
  // The body height the answers were at: the truth is the clip's body at --scale.
  const double truth_m = o.scale * model.height_m();
  report["look_ahead_ms"] = 1e3 * o.look_ahead_s;
  report["predicted"] = o.predict && o.look_ahead_s > 0;
  report["scale"] = o.scale;
  report["eye_height_m"] = o.scale * eye_height_m(model);
  report["body_height_m_told"] = o.body_height_m;
  report["body_height_m_true"] = truth_m;
  std::vector<double> at_5s, last_s, heights_5s;
  double clip_end = 0;
  for (const auto& [t, h] : all.heights) clip_end = std::max(clip_end, t);
  for (const auto& [t, h] : all.heights) {
    if (h <= 0) continue;
    if (t >= 5 && t < 5.5) {
      at_5s.push_back(100 * std::abs(h / truth_m - 1));
      heights_5s.push_back(h);
    }
    if (t >= clip_end - 1) last_s.push_back(100 * std::abs(h / truth_m - 1));
  }
  report["body_height_m_at_5s"] = heights_5s.empty() ? 0.0 : percentile(heights_5s, 0.5);
  report["height_error_pct_at_5s"] = at_5s.empty() ? -1.0 : percentile(at_5s, 1.0);
  report["height_error_pct_last_s"] = last_s.empty() ? -1.0 : percentile(last_s, 1.0);
  report["height_step_max_mm"] = 1000 * all.height_step_m;
  if (!all.ages.empty()) {
    json ages = json::array();
    for (size_t k = 0; k < all.ages.size(); ++k) {
      const SessionReport::AgeSums& sums = all.ages[k];
      if (sums.n == 0) continue;
      const double cm = 100 / static_cast<double>(sums.n);
      ages.push_back({{"age_frames", k},
                      {"lower_cm", cm * sums.lower},
                      {"standing_cm", cm * sums.standing},
                      {"head_cm", cm * sums.head},
                      {"lower_relative_cm", cm * sums.relative},
                      {"standing_relative_cm", cm * sums.standing_relative}});
    }
    report["window_lower_by_age"] = ages;
  }
  return report;
}

// The flags as Options; the plan an --action names goes to `action`, which o->action points at.
Status read_options(const Flags& a, Options* o, dno::ContactPlan* action) {
  FUSION_ASSIGN_OR_RETURN(o->rate, a.positive_number("--rate", 90.0));
  FUSION_ASSIGN_OR_RETURN(o->seconds, a.positive_number("--seconds", 10.0));
  FUSION_ASSIGN_OR_RETURN(o->sessions, a.positive("--sessions", 1));
  o->session_prefix = a.get("--session-prefix", "");
  FUSION_ASSIGN_OR_RETURN(o->noise_cm, a.number("--noise-cm", 0.0));
  FUSION_ASSIGN_OR_RETURN(o->dropout_every, a.number("--dropout-every", 0.0));
  FUSION_ASSIGN_OR_RETURN(o->dropout_seconds, a.number("--dropout-seconds", 0.0));
  o->noise_m = o->noise_cm * 0.01;
  if (a.has("--scale") && a.has("--eye-height"))
    return Status::error(ErrorCode::kInvalidArgument, "--scale or --eye-height, not both");
  FUSION_ASSIGN_OR_RETURN(const double scale, a.positive_number("--scale", 1.0));
  o->scale = static_cast<float>(scale);
  if (a.has("--eye-height")) {
    FUSION_ASSIGN_OR_RETURN(const double eye, a.positive_number("--eye-height", 1.6));
    o->scale = static_cast<float>(eye / eye_height_m(*body::BodyModel::default_body()));
  }
  FUSION_ASSIGN_OR_RETURN(const double look_ahead_ms, a.number("--look-ahead-ms", 0.0));
  if (look_ahead_ms > 200)
    return Status::error(ErrorCode::kInvalidArgument, "--look-ahead-ms: at most 200");
  o->look_ahead_s = look_ahead_ms * 1e-3;
  const std::string predict = a.get("--predict", "yes");
  if (predict != "yes" && predict != "no")
    return Status::error(ErrorCode::kInvalidArgument, "--predict: yes or no");
  o->predict = predict == "yes";
  const double clip_height_m = o->scale * body::BodyModel::default_body()->height_m();
  FUSION_ASSIGN_OR_RETURN(const double told, a.number("--body-height", clip_height_m));
  o->body_height_m = static_cast<float>(told);
  if (o->scale < 0.5f || o->scale > 1.5f || told < 0 || told > 3)
    return Status::error(ErrorCode::kInvalidArgument,
                         "--scale must be in [0.5, 1.5] and --body-height in [0, 3] m");
  o->token = a.has("--token") ? a.get("--token") : "";
  o->record = a.has("--record") ? a.get("--record") : "";
  if (a.has("--action")) {
    FUSION_ASSIGN_OR_RETURN(
        *action, dno::load_contact_plan(cat(FUSION_CONTACT_PLANS, "/", a.get("--action"), ".json"),
                                        *body::BodyModel::default_body()));
    o->action = action;
    FUSION_ASSIGN_OR_RETURN(o->action_at_s, a.number("--action-at", 1.0));
    o->send_action = a.get("--action-send", "yes") != "no";
  }
  if (o->rate <= 0 || o->rate > 1000 || o->seconds <= 0)
    return Status::error(ErrorCode::kInvalidArgument,
                         "--rate must be in (0, 1000] and --seconds > 0");
  o->hands = a.has("--hands") ? a.get("--hands") : "tips";
  const std::string& hands = o->hands;
  if (hands == "tips")
    o->hand_parts = protocol::kFingertipParts;
  else if (hands == "joints")
    o->hand_parts = protocol::kHandJointParts;
  else if (hands == "none")
    o->hand_parts = 0;
  else
    return Status::error(ErrorCode::kInvalidArgument, "--hands: tips, joints or none");
  return ok_status();
}

// The recording --record asks for, opened; none without it.
Result<std::optional<protocol::RecordWriter>> open_recorder(const std::string& path) {
  if (path.empty()) return std::optional<protocol::RecordWriter>();
  FUSION_ASSIGN_OR_RETURN(protocol::RecordWriter w, protocol::RecordWriter::open(path));
  return std::optional<protocol::RecordWriter>(std::move(w));
}

// Record only (no --source): every pose the subscriber sees, for --seconds.
Status record_subscribed(const Flags& a, const Options& o, protocol::RecordWriter* recorder) {
  if (!a.has("--subscribe") || recorder == nullptr)
    return Status::error(ErrorCode::kInvalidArgument,
                         "give --source and --endpoint, or --subscribe and --record");
  FUSION_ASSIGN_OR_RETURN(auto sub, client::Subscriber::connect(a.get("--subscribe"), {}));
  int64_t poses = 0;
  const int64_t end = steady_now_us() + static_cast<int64_t>(o.seconds * 1e6);
  while (steady_now_us() < end) {
    if (auto p = sub->receive(100)) {
      FUSION_RETURN_IF_ERROR(recorder->write(static_cast<uint64_t>(steady_now_us()), *p));
      ++poses;
    }
  }
  std::printf("recorded %lld poses to %s\n", static_cast<long long>(poses), o.record.c_str());
  return ok_status();
}

// The clips (or the recording) of --source for `sessions` sessions, each clip two frames long at
// least: at_time() interpolates between two.
Status load_clips(const Flags& a, int sessions, const std::shared_ptr<const body::BodyModel>& model,
                  std::vector<Clip>* clips, Recorded* recorded) {
  FUSION_RETURN_IF_ERROR(load_source(a.get("--source"),
                                     a.has("--split") ? a.get("--split") : "test", sessions, model,
                                     clips, recorded));
  for (const Clip& c : *clips)
    if (c.frames.size() < 2)
      return Status::error(ErrorCode::kInvalidArgument, cat("clip '", c.name, "' is too short"));
  return ok_status();
}

// A subscriber on the side (--subscribe): counts the poses of every session, as a viewer would
// see them, on a thread of its own from start() to stop(). Both are called from one thread.
class PoseWatcher {
 public:
  Status start(const std::string& url) {
    FUSION_ASSIGN_OR_RETURN(subscriber_, client::Subscriber::connect(url, {}));
    // ZeroMQ's subscription reaches the publisher after the connect returns: poses published
    // before it arrives are not this subscriber's ("slow joiner"). Let it settle first.
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    thread_ = std::thread([this] {
      while (!done_)
        if (subscriber_->receive(50)) ++poses_;
    });
    return ok_status();
  }

  // After the sessions: the poses still on their way get a moment to arrive.
  void stop() {
    if (watching()) std::this_thread::sleep_for(std::chrono::milliseconds(300));
    done_ = true;
    if (thread_.joinable()) thread_.join();
  }

  bool watching() const { return subscriber_ != nullptr; }
  int64_t poses() const { return poses_.load(); }

  // A run that fails after start() (a bad --in-process config) still ends its thread.
  ~PoseWatcher() {
    done_ = true;
    if (thread_.joinable()) thread_.join();
  }

 private:
  std::unique_ptr<client::Subscriber> subscriber_;
  std::atomic<int64_t> poses_{0};
  std::atomic<bool> done_{false};
  std::thread thread_;
};

// The service settings --in-process names (a fusion-serve config, or default: the built-in
// ones), with the prior --model names.
Result<service::ServeParams> in_process_params(const Flags& a) {
  service::ServeParams serve;
  serve.model = a.get("--model", FUSION_DEFAULT_MODEL);
  if (a.get("--in-process") != "default")
    FUSION_RETURN_IF_ERROR(service::apply_config(a.get("--in-process"), &serve));
  if (a.has("--model")) serve.model = a.get("--model");
  FUSION_RETURN_IF_ERROR(service::validate(serve));
  return serve;
}

// In process: the sessions one after another through the streaming solver, a clip each in turn;
// the optimiser steps a tick ran (--steps).
Result<int> replay_in_process(const Flags& a, const Options& o, const std::vector<Clip>& clips,
                              const std::shared_ptr<const body::BodyModel>& model,
                              std::vector<SessionReport>* reports) {
  if (clips.empty())
    return Status::error(ErrorCode::kInvalidArgument, "--in-process replays clips, not recordings");
  FUSION_ASSIGN_OR_RETURN(const service::ServeParams serve, in_process_params(a));
  FUSION_ASSIGN_OR_RETURN(const int steps, a.positive("--steps", serve.stream.max_steps));
  at::set_num_threads(serve.threads);
  FUSION_ASSIGN_OR_RETURN(diffusion::Prior prior, diffusion::load_prior(serve.model));
  const stream::StreamModel stream_model(std::move(prior), model, serve.stream);
  for (size_t i = 0; i < reports->size(); ++i)
    run_in_process(clips[i % clips.size()], o, stream_model, steps, &(*reports)[i]);
  return steps;
}

// Over the network: the sessions at once, each on a thread of its own with a clip in turn (none
// when replaying a recording); recorder: null, or where the first session's messages go.
void replay_over_network(const Options& o, const std::vector<Clip>& clips, const Recorded& recorded,
                         const body::BodyModel& model, protocol::RecordWriter* recorder,
                         std::vector<SessionReport>* reports) {
  std::mutex record_mutex;
  std::vector<std::thread> threads;
  for (size_t i = 0; i < reports->size(); ++i) {
    const Clip* clip = clips.empty() ? nullptr : &clips[i % clips.size()];
    threads.emplace_back(run_session, static_cast<int>(i), clip, &recorded, std::cref(o),
                         std::cref(model), recorder, &record_mutex, &(*reports)[i]);
  }
  for (auto& t : threads) t.join();
}

// The sessions' reports merged. A session the service refused (full, wrong token) or that got
// no answer is counted, not merged, and not fatal: the over-the-limit run needs the others'
// figures and the refusal's text.
struct Merged {
  SessionReport all;      // the sessions that ran
  StreamQuality quality;  // of their answered streams, each measured on its own
  int refused = 0, unanswered = 0;
  std::string refusal, no_answer;  // the first refused and unanswered session's error
};

// An error when every session failed.
Result<Merged> merge_reports(const std::vector<SessionReport>& reports, double rate) {
  Merged m;
  for (const SessionReport& r : reports) {
    if (r.refused) {
      if (m.refused++ == 0) m.refusal = r.error;
      continue;
    }
    if (r.unanswered) {
      if (m.unanswered++ == 0) m.no_answer = r.error;
      continue;
    }
    m.all.merge(r);
    m.quality.merge(stream_quality(r.answered, r.captured, rate));
  }
  if (m.refused + m.unanswered == static_cast<int>(reports.size()))
    return Status::error(ErrorCode::kIoError,
                         cat("every session failed: ", m.refused > 0 ? m.refusal : m.no_answer));
  return m;
}

// The run's settings and how many of its sessions failed, as the report's JSON fields.
json run_settings(const Flags& a, const Options& o, const Merged& m) {
  json report;
  report["source"] = a.get("--source");
  report["endpoint"] = o.endpoint;
  report["rate_hz"] = o.rate;
  report["seconds"] = o.seconds;
  report["sessions"] = o.sessions;
  report["sessions_refused"] = m.refused;
  if (m.refused > 0) report["refusal"] = m.refusal;
  report["sessions_unanswered"] = m.unanswered;
  if (m.unanswered > 0) report["no_answer"] = m.no_answer;
  report["hands"] = o.hands;
  report["noise_cm"] = o.noise_cm;
  return report;
}

// --action's plan and its site pairs' distance in every session's poses at its contact times,
// as the report's JSON fields.
json action_figures(const Options& o, const std::vector<SessionReport>& reports) {
  std::vector<double> contact;
  for (const SessionReport& r : reports)
    contact.insert(contact.end(), r.contact_m.begin(), r.contact_m.end());
  json report;
  report["action"] = o.action->name;
  report["action_at_s"] = o.action_at_s;
  report["action_sent"] = o.send_action;
  report["action_poses"] = contact.size();
  report["action_contact_cm_median"] = 100 * percentile(contact, 0.5);
  report["action_contact_cm_min"] = 100 * percentile(contact, 0.0);
  report["action_contact_cm_max"] = 100 * percentile(contact, 1.0);
  return report;
}

// The whole report; in_process_steps: set only in process, where no session has a connection
// of its own to report.
json report_json(const Flags& a, const Options& o, const body::BodyModel& model,
                 const std::vector<SessionReport>& reports, const Merged& m,
                 std::optional<int> in_process_steps, const PoseWatcher& watcher) {
  json report = run_settings(a, o, m);
  report.update(figures(m.all, m.quality, o, model));
  if (!in_process_steps) {
    json each = json::array();
    for (const SessionReport& r : reports) each.push_back(r.to_json());
    report["per_session"] = each;
  }
  if (watcher.watching()) report["subscriber_poses"] = watcher.poses();
  // latency_ms_* are the ticks' durations in process: nothing travels.
  if (in_process_steps) report["in_process_steps"] = *in_process_steps;
  if (o.action != nullptr) report.update(action_figures(o, reports));
  return report;
}

// Writes the report to `out`, making its folder.
Status write_report(const std::string& out, const json& report) {
  if (!fs::path(out).parent_path().empty()) fs::create_directories(fs::path(out).parent_path());
  std::ofstream f(out);
  f << report.dump(2) << "\n";
  if (!f) return Status::error(ErrorCode::kIoError, cat("'", out, "': cannot write"));
  return ok_status();
}

// The sessions that failed and the headline figures, on stdout.
void print_summary(const json& report, const Merged& m, int sessions) {
  if (m.refused > 0)
    std::printf("%d of %d sessions refused: %s\n", m.refused, sessions, m.refusal.c_str());
  if (m.unanswered > 0)
    std::printf("%d of %d sessions got no answer: %s\n", m.unanswered, sessions,
                m.no_answer.c_str());
  std::printf(
      "%lld frames sent, %lld poses back; latency p50 %.2f ms p99 %.2f ms; tracked %.2f cm, "
      "MPJPE %.2f cm (body %.2f, lower %.2f cm; standing legs %.2f cm); skating %.1f%% "
      "(capture %.1f%%), jitter %.0f (capture %.0f), feet in contact off by %.2f cm (mean %+.2f)\n",
      static_cast<long long>(m.all.sent), static_cast<long long>(m.all.received),
      report["latency_ms_p50"].get<double>(), report["latency_ms_p99"].get<double>(),
      report["tracked_error_cm"].get<double>(), report["mpjpe_cm"].get<double>(),
      report["mpjpe_body_cm"].get<double>(), report["mpjpe_lower_cm"].get<double>(),
      report["mpjpe_lower_standing_cm"].get<double>(), 100 * m.quality.skating,
      100 * m.quality.capture_skating, m.quality.jitter, m.quality.capture_jitter,
      report["foot_contact_height_error_cm"].get<double>(),
      report["foot_contact_height_bias_cm"].get<double>());
}

// In process: the solved windows' lower body against the capture at a few frame ages, on stdout.
void print_window_by_age(const json& report) {
  std::printf("window lower body by age (frames from the newest): ");
  for (const json& age : report["window_lower_by_age"]) {
    const auto k = age["age_frames"].get<int>();
    if (k % 15 == 0 || k == 3 || k == 6)
      std::printf("%d: %.1f/%.1f/%.1f  ", k, age["lower_cm"].get<double>(),
                  age["standing_cm"].get<double>(), age["head_cm"].get<double>());
  }
  std::printf("cm (window/standing/window head)\n");
}

Status run(const Flags& a) {
  // The options, the plan an --action names, and the recording --record asks for.
  Options o;
  dno::ContactPlan action;
  FUSION_RETURN_IF_ERROR(read_options(a, &o, &action));
  FUSION_ASSIGN_OR_RETURN(std::optional<protocol::RecordWriter> recorder, open_recorder(o.record));
  protocol::RecordWriter* const writer = recorder ? &*recorder : nullptr;
  if (!a.has("--source")) return record_subscribed(a, o, writer);
  // To a service (--endpoint) or through the solver here (--in-process).
  o.endpoint = a.get("--endpoint");
  const bool in_process = a.has("--in-process");
  if (in_process == a.has("--endpoint"))
    return Status::error(ErrorCode::kInvalidArgument,
                         "give --source with one of --endpoint and --in-process");
  // The clips or the recording to play.
  const auto model = body::BodyModel::default_body();
  std::vector<Clip> clips;
  Recorded recorded;
  FUSION_RETURN_IF_ERROR(load_clips(a, o.sessions, model, &clips, &recorded));
  // The sessions, with --subscribe watched by a subscriber on the side.
  PoseWatcher watcher;
  if (a.has("--subscribe")) FUSION_RETURN_IF_ERROR(watcher.start(a.get("--subscribe")));
  std::vector<SessionReport> reports(static_cast<size_t>(o.sessions));
  std::optional<int> in_process_steps;
  if (in_process) {
    FUSION_ASSIGN_OR_RETURN(in_process_steps, replay_in_process(a, o, clips, model, &reports));
  } else {
    replay_over_network(o, clips, recorded, *model, writer, &reports);
  }
  watcher.stop();
  // Their figures merged, the report written and summed up.
  FUSION_ASSIGN_OR_RETURN(const Merged merged, merge_reports(reports, o.rate));
  const json report = report_json(a, o, *model, reports, merged, in_process_steps, watcher);
  FUSION_RETURN_IF_ERROR(write_report(a.get("--out"), report));
  print_summary(report, merged, o.sessions);
  if (in_process) print_window_by_age(report);
  return ok_status();
}

}  // namespace

int main(int argc, char** argv) {
  return run_tool("fusion-replay", kSynopsis, kFlags, argc, argv, run);
}
