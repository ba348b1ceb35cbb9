// fusion-make --object: full-body motion that follows a moving object with a grasp (paper,
// section 4), by DNO on the prior.
//
// A ManipNet session (or a folder of them) is evaluated against its captured hands: windows of
// 4 s in which the object moves at least 10 cm after the grasp frame and a hand holds it (its
// captured keypoints stay within 5 cm of rigid in the object's frame, on average: ManipNet's
// hands regrasp and turn objects in the hand), the most rigidly held first, not overlapping. The
// grasp is taken from the capture at the grasp frame for every holding hand, and the result is
// compared with the capture after it. An object trajectory file (.bvh or .json) with --grasp
// FILE.json is made without a reference.
#include <torch/torch.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "body/kinematics_torch.h"
#include "body/skeleton.h"
#include "core/strings.h"
#include "data/object_capture.h"
#include "diffusion/trainer.h"
#include "dno/object_task.h"
#include "dno/optimizer.h"
#include "make.h"
#include "motion/metrics.h"

namespace fusion::tools {
namespace {

namespace fs = std::filesystem;
using Eigen::Isometry3d;
using Eigen::Vector3d;
using nlohmann::json;

constexpr double kFps = 30;
constexpr int kWindow = 120;
constexpr double kHoldM = 0.05;   // a hand holds when it stays this close to rigid
constexpr double kMovesM = 0.10;  // and the object moves at least this far after the grasp
constexpr int kStride = 30;       // candidate window starts

// How far hand `side`'s captured keypoints stray from a rigid grasp taken at frame g, over
// frames [g, end): mean metres.
double rigidity_m(const data::ObjectCapture& c, int side, int g, int end) {
  const Isometry3d to_object = c.object.poses[static_cast<size_t>(g)].inverse();
  double sum = 0;
  int n = 0;
  for (int f = g; f < end; ++f) {
    const Isometry3d& o = c.object.poses[static_cast<size_t>(f)];
    for (int k = 0; k < data::kHandKeypoints; ++k) {
      const size_t i = static_cast<size_t>(side * data::kHandKeypoints + k);
      sum += (o * (to_object * c.hands[static_cast<size_t>(g)][i]) -
              c.hands[static_cast<size_t>(f)][i])
                 .norm();
      ++n;
    }
  }
  return n ? sum / n : 0;
}

double object_travel_m(const data::ObjectCapture& c, int g, int end) {
  double most = 0;
  for (int f = g; f < end; ++f)
    most = std::max(most, (c.object.poses[static_cast<size_t>(f)].translation() -
                           c.object.poses[static_cast<size_t>(g)].translation())
                              .norm());
  return most;
}

struct Window {
  int start = 0;
  std::vector<int> hands;  // 0 left, 1 right
  double rigidity_m = 0;   // of the most rigid holding hand
};

std::vector<Window> holding_windows(const data::ObjectCapture& c, int grasp_frame) {
  std::vector<Window> out;
  const int frames = static_cast<int>(c.hands.size());
  for (int s = 0; s + kWindow <= frames; s += kStride) {
    const int g = s + grasp_frame, end = s + kWindow;
    if (object_travel_m(c, g, end) < kMovesM) continue;
    Window w{s, {}, kHoldM};
    for (int side = 0; side < 2; ++side) {
      const double r = rigidity_m(c, side, g, end);
      if (r >= kHoldM) continue;
      w.hands.push_back(side);
      w.rigidity_m = std::min(w.rigidity_m, r);
    }
    if (!w.hands.empty()) out.push_back(w);
  }
  return out;
}

// Up to `count` windows that do not overlap, the most rigidly held first, in time order.
std::vector<Window> most_held(std::vector<Window> found, int count) {
  std::sort(found.begin(), found.end(),
            [](const Window& a, const Window& b) { return a.rigidity_m < b.rigidity_m; });
  std::vector<Window> chosen;
  for (const Window& w : found) {
    if (static_cast<int>(chosen.size()) == count) break;
    if (std::none_of(chosen.begin(), chosen.end(),
                     [&](const Window& c) { return std::abs(c.start - w.start) < kWindow; }))
      chosen.push_back(w);
  }
  std::sort(chosen.begin(), chosen.end(),
            [](const Window& a, const Window& b) { return a.start < b.start; });
  return chosen;
}

struct Outcome {
  json row;
  std::string md;
};

// One window: optimise, write the motion and grasp, and score it against the capture (when
// `reference` has frames).
Result<Outcome> make_window(const diffusion::Prior& prior, const body::TorchBody& tb,
                            const body::BodyModel& model, const dno::Schedule& schedule, int seed,
                            const std::string& name, const std::vector<Isometry3d>& object,
                            const dno::Grasp& grasp, const data::ObjectCapture* reference,
                            int start, const std::vector<int>& hands, const std::string& out) {
  const int n = static_cast<int>(object.size());
  const auto t0 = std::chrono::steady_clock::now();
  torch::manual_seed(static_cast<uint64_t>(seed));
  const at::Tensor z0 = torch::randn({1, n, motion::kFeatureDim});
  const dno::DnoResult r =
      dno::optimize(prior, tb, dno::object_task(object, grasp, model), z0, schedule);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  torch::NoGradGuard no_grad;
  const motion::Decoded d = motion::decode_canonical(tb, r.features);
  const at::Tensor positions = d.fk.positions[0].to(at::kFloat).contiguous();  // (N, 65, 3)
  auto p = positions.accessor<float, 3>();
  auto ours = [&](int f, int k) { return Vector3d(p[f][k][0], p[f][k][1], p[f][k][2]); };

  double target = 0, hand = 0, tips = 0, rigid = 0, penetration = 0;
  int nt = 0, nh = 0, ntips = 0, frames = 0;
  for (int f = grasp.frame; f < n; ++f, ++frames) {
    const auto held = dno::held_positions(grasp, object[static_cast<size_t>(f)]);
    for (size_t k = 0; k < held.size(); ++k, ++nt)
      target += (ours(f, grasp.keypoints[k]) - held[k]).norm();
    std::array<Eigen::Vector3f, body::kNumKeypoints> frame;
    for (int k = 0; k < body::kNumKeypoints; ++k) frame[k] = ours(f, k).cast<float>();
    penetration += dno::finger_penetration_m(model, frame, hands);
    if (reference == nullptr) continue;
    const auto& captured = reference->hands[static_cast<size_t>(start + f)];
    for (int side : hands) {
      const auto keys = data::hand_keypoints(side == 0);
      for (size_t k = 0; k < keys.size(); ++k) {
        const double e =
            (ours(f, keys[k]) - captured[static_cast<size_t>(side * data::kHandKeypoints) + k])
                .norm();
        if (k <= static_cast<size_t>(body::kNumHandJoints)) {
          hand += e;
          ++nh;
        } else {
          tips += e;
          ++ntips;
        }
      }
    }
  }
  if (reference != nullptr)
    for (int side : hands)
      rigid += rigidity_m(*reference, side, start + grasp.frame, start + n) / hands.size();
  auto mean_cm = [](double sum, int count) { return count ? 100 * sum / count : 0.0; };
  const double skating = 100 * motion::skating_ratio(d.fk.positions[0], kFps);
  const data::Sequence seq = sequence_of(d, name, kFps);
  FUSION_RETURN_IF_ERROR(write_motion(seq, model, out));
  std::vector<std::vector<Eigen::Vector3f>> held(static_cast<size_t>(n));
  for (int f = grasp.frame; f < n; ++f)
    for (const Vector3d& x : dno::held_positions(grasp, object[static_cast<size_t>(f)]))
      held[static_cast<size_t>(f)].push_back(x.cast<float>());
  FUSION_RETURN_IF_ERROR(write_preview(seq, positions, held, out));
  std::ofstream(cat(out, "/", name, ".grasp.json")) << dno::grasp_json(grasp) << "\n";

  std::string hand_names;
  for (int side : hands) hand_names += cat(hand_names.empty() ? "" : "+", side ? "right" : "left");
  Outcome o;
  o.row = {{"name", name},
           {"start_frame", start},
           {"grasp_frame", grasp.frame},
           {"hands", hand_names},
           {"target_error_cm", mean_cm(target, nt)},
           {"penetration_cm", frames ? 100 * penetration / frames : 0.0},
           {"skating_ratio", skating},
           {"seconds", seconds}};
  if (reference != nullptr) {
    o.row["hand_error_cm"] = mean_cm(hand, nh);
    o.row["fingertip_error_cm"] = mean_cm(tips, ntips);
    o.row["capture_rigidity_cm"] = 100 * rigid;
  }
  char line[512];
  std::snprintf(line, sizeof line, "| %s | %s | %.2f | %.2f | %.2f | %.2f | %.2f | %.1f | %.1f |\n",
                name.c_str(), hand_names.c_str(), o.row.value("hand_error_cm", 0.0),
                o.row.value("fingertip_error_cm", 0.0), o.row["target_error_cm"].get<double>(),
                o.row.value("capture_rigidity_cm", 0.0), o.row["penetration_cm"].get<double>(),
                skating, seconds);
  o.md = line;
  std::fprintf(stderr, "fusion-make %s: %s", name.c_str(), line);
  return o;
}

}  // namespace

Status run_objects(const Flags& a) {
  const auto model = body::BodyModel::default_body();
  const std::string path = a.get("--object"), out = a.get("--out");
  FUSION_ASSIGN_OR_RETURN(const dno::Schedule schedule,
                          dno::schedule(a.has("--schedule") ? a.get("--schedule") : "plans"));
  FUSION_ASSIGN_OR_RETURN(const int seed, a.positive("--seed", 1));
  FUSION_ASSIGN_OR_RETURN(const int windows, a.positive("--windows", 2));
  FUSION_ASSIGN_OR_RETURN(const double grasp_at, a.number("--grasp-frame", 40));
  const int grasp_frame = static_cast<int>(grasp_at);
  if (grasp_frame >= kWindow)
    return Status::error(
        ErrorCode::kInvalidArgument,
        cat("--grasp-frame ", grasp_frame, " is outside the ", kWindow, "-frame window"));
  FUSION_ASSIGN_OR_RETURN(const diffusion::Prior prior, diffusion::load_prior(a.get("--model")));
  const body::TorchBody tb(*model);
  fs::create_directories(out);
  json report = {{"model", a.get("--model")}, {"schedule", schedule.name},
                 {"window_frames", kWindow},  {"fps", kFps},
                 {"windows", json::array()},  {"sessions", json::array()}};
  std::string md =
      "| window | hands | hand joints cm | fingertips cm | to grasp cm | capture off rigid cm | "
      "penetration cm | skating % | s |\n|---|---|---|---|---|---|---|---|---|\n";

  if (fs::is_regular_file(path)) {  // a trajectory and a grasp, no reference
    if (!a.has("--grasp"))
      return Status::error(ErrorCode::kInvalidArgument,
                           "--object FILE needs --grasp FILE.json (a ManipNet session folder "
                           "takes its grasp from the capture)");
    FUSION_ASSIGN_OR_RETURN(const double units, a.positive_number("--units-m", 1.0));
    FUSION_ASSIGN_OR_RETURN(const data::ObjectTrajectory t,
                            data::load_object_trajectory(path, units, kFps));
    FUSION_ASSIGN_OR_RETURN(const dno::Grasp grasp, dno::load_grasp(a.get("--grasp")));
    FUSION_ASSIGN_OR_RETURN(const double first, a.number("--start-frame", 0));
    const size_t s = static_cast<size_t>(first);
    if (s + kWindow > t.poses.size())
      return Status::error(ErrorCode::kInvalidArgument,
                           cat(path, ": ", t.poses.size(), " frames at ", kFps,
                               " fps; a window from ", s, " needs ", kWindow));
    const std::vector<Isometry3d> object(t.poses.begin() + static_cast<long>(s),
                                         t.poses.begin() + static_cast<long>(s + kWindow));
    std::vector<int> hands;
    for (int side = 0; side < 2; ++side)
      for (int k : grasp.keypoints)
        for (int h : data::hand_keypoints(side == 0))
          if (h == k && (hands.empty() || hands.back() != side)) hands.push_back(side);
    FUSION_ASSIGN_OR_RETURN(Outcome o, make_window(prior, tb, *model, schedule, seed, t.name,
                                                   object, grasp, nullptr, 0, hands, out));
    report["windows"].push_back(o.row);
    md += o.md;
  } else {
    std::vector<std::string> sessions;
    if (fs::exists(fs::path(path) / "leftHand.bvh")) {
      sessions.push_back(path);
    } else if (fs::is_directory(path)) {
      for (const auto& e : fs::directory_iterator(path))
        if (fs::exists(e.path() / "leftHand.bvh")) sessions.push_back(e.path().string());
      std::sort(sessions.begin(), sessions.end());
    }
    if (sessions.empty())
      return Status::error(ErrorCode::kNotFound,
                           cat(path,
                               ": no ManipNet session (a folder with leftHand.bvh, "
                               "rightHand.bvh and <object>.bvh) and not a file"));
    std::string session_md =
        "| session | windows | hand joints cm | fingertips cm | to grasp cm | penetration cm | "
        "skating % |\n|---|---|---|---|---|---|---|\n";
    for (const std::string& dir : sessions) {
      FUSION_ASSIGN_OR_RETURN(const data::ObjectCapture raw,
                              data::load_object_capture(dir, model, kFps));
      const data::ObjectCapture c = data::transformed(raw, data::place_scene(raw));
      const std::vector<Window> found = holding_windows(c, grasp_frame);
      const std::vector<Window> chosen = most_held(found, windows);
      json sums = {{"hand_error_cm", 0.0},
                   {"fingertip_error_cm", 0.0},
                   {"target_error_cm", 0.0},
                   {"penetration_cm", 0.0},
                   {"skating_ratio", 0.0}};
      for (const Window& w : chosen) {
        const std::vector<Isometry3d> object(c.object.poses.begin() + w.start,
                                             c.object.poses.begin() + w.start + kWindow);
        std::vector<int> keys;
        std::vector<Vector3d> world;
        const auto& at_grasp = c.hands[static_cast<size_t>(w.start + grasp_frame)];
        for (int side : w.hands) {
          const auto hk = data::hand_keypoints(side == 0);
          for (size_t k = 0; k < hk.size(); ++k) {
            keys.push_back(hk[k]);
            world.push_back(at_grasp[static_cast<size_t>(side * data::kHandKeypoints) + k]);
          }
        }
        const dno::Grasp grasp = dno::grasp_from_points(grasp_frame, keys, world,
                                                        object[static_cast<size_t>(grasp_frame)]);
        FUSION_ASSIGN_OR_RETURN(
            Outcome o, make_window(prior, tb, *model, schedule, seed, cat(c.name, "_", w.start),
                                   object, grasp, &c, w.start, w.hands, out));
        for (auto& [k, v] : sums.items()) v = v.get<double>() + o.row[k].get<double>();
        report["windows"].push_back(o.row);
        md += o.md;
      }
      const double count = std::max<double>(1, static_cast<double>(chosen.size()));
      json session = {
          {"name", c.name}, {"windows", chosen.size()}, {"holding_windows_found", found.size()}};
      for (auto& [k, v] : sums.items()) session[k] = v.get<double>() / count;
      report["sessions"].push_back(session);
      char line[256];
      std::snprintf(
          line, sizeof line, "| %s | %zu | %.2f | %.2f | %.2f | %.2f | %.1f |\n", c.name.c_str(),
          chosen.size(), session["hand_error_cm"].get<double>(),
          session["fingertip_error_cm"].get<double>(), session["target_error_cm"].get<double>(),
          session["penetration_cm"].get<double>(), session["skating_ratio"].get<double>());
      session_md += line;
    }
    md = session_md + "\n" + md;
  }
  std::ofstream(cat(out, "/objects.json")) << report.dump(2) << "\n";
  std::ofstream(cat(out, "/objects.md")) << md;
  std::printf("%s", md.c_str());
  return ok_status();
}

}  // namespace fusion::tools
