#include "data/object_capture.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "body/kinematics.h"
#include "body/skeleton.h"
#include "core/strings.h"
#include "data/bvh.h"
#include "data/retarget.h"

namespace fusion::data {
namespace {

namespace fs = std::filesystem;
using Eigen::Isometry3d;
using Eigen::Quaterniond;
using Eigen::Vector3d;

// Source frame time t (seconds) as a pair of neighbouring frames and the fraction between them.
struct Sample {
  int a = 0, b = 0;
  double w = 0;
};
std::vector<Sample> resample_times(int frames, double source_fps, double fps) {
  std::vector<Sample> out;
  if (frames < 1) return out;
  const double duration = (frames - 1) / source_fps;
  const int n = fps > 0 ? static_cast<int>(std::floor(duration * fps + 1e-6)) + 1 : frames;
  for (int k = 0; k < n; ++k) {
    const double s = fps > 0 ? k / fps * source_fps : k;
    Sample m;
    m.a = std::min(static_cast<int>(std::floor(s)), frames - 1);
    m.b = std::min(m.a + 1, frames - 1);
    m.w = s - m.a;
    out.push_back(m);
  }
  return out;
}

Isometry3d blend(const Isometry3d& a, const Isometry3d& b, double w) {
  Isometry3d t = Isometry3d::Identity();
  t.linear() = Quaterniond(a.linear()).slerp(w, Quaterniond(b.linear())).toRotationMatrix();
  t.translation() = (1 - w) * a.translation() + w * b.translation();
  return t;
}

std::vector<Isometry3d> resampled(const std::vector<Isometry3d>& poses, double source_fps,
                                  double fps) {
  std::vector<Isometry3d> out;
  for (const Sample& s : resample_times(static_cast<int>(poses.size()), source_fps, fps))
    out.push_back(blend(poses[static_cast<size_t>(s.a)], poses[static_cast<size_t>(s.b)], s.w));
  return out;
}

Result<int> object_root(const BvhMotion& bvh, const std::string& path) {
  for (int j = 0; j < static_cast<int>(bvh.joints().size()); ++j) {
    if (bvh.joints()[static_cast<size_t>(j)].parent >= 0) continue;
    int position = 0, rotation = 0;
    for (BvhChannel c : bvh.joints()[static_cast<size_t>(j)].channels)
      (c <= BvhChannel::kZposition ? position : rotation) += 1;
    if (position == 3 && rotation == 3) return j;
  }
  return Status::error(ErrorCode::kInvalidArgument,
                       cat(path, ": no root joint with 3 position and 3 rotation channels"));
}

Result<ObjectTrajectory> trajectory_from_json(const std::string& path, double fps) {
  std::ifstream in(path);
  if (!in) return Status::error(ErrorCode::kNotFound, cat(path, ": cannot open"));
  nlohmann::json js;
  try {
    js = nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& e) {
    return Status::error(ErrorCode::kInvalidArgument, cat(path, ": not JSON: ", e.what()));
  }
  auto bad = [&](const std::string& field, const std::string& what) {
    return Status::error(ErrorCode::kInvalidArgument, cat(path, ": ", field, ": ", what));
  };
  if (!js.is_object()) return bad("(root)", "expected an object");
  if (!js.contains("fps") || !js["fps"].is_number() || js["fps"].get<double>() <= 0)
    return bad("fps", "expected a positive number");
  if (!js.contains("poses") || !js["poses"].is_array() || js["poses"].empty())
    return bad("poses", "expected a non-empty array");
  std::vector<Isometry3d> poses;
  for (size_t i = 0; i < js["poses"].size(); ++i) {
    const auto& p = js["poses"][i];
    const std::string at = cat("poses[", i, "]");
    auto numbers = [&](const char* key, size_t n) -> Result<std::vector<double>> {
      if (!p.is_object() || !p.contains(key) || !p[key].is_array() || p[key].size() != n)
        return bad(cat(at, ".", key), cat("expected ", n, " numbers"));
      std::vector<double> v;
      for (const auto& x : p[key]) {
        if (!x.is_number() || !std::isfinite(x.get<double>()))
          return bad(cat(at, ".", key), cat("expected ", n, " finite numbers"));
        v.push_back(x.get<double>());
      }
      return v;
    };
    FUSION_ASSIGN_OR_RETURN(const auto t, numbers("position", 3));
    FUSION_ASSIGN_OR_RETURN(const auto q, numbers("rotation", 4));
    const Quaterniond r(q[0], q[1], q[2], q[3]);
    if (std::abs(r.norm() - 1) > 1e-3)
      return bad(cat(at, ".rotation"), "expected a unit quaternion [w, x, y, z]");
    Isometry3d pose = Isometry3d::Identity();
    pose.linear() = r.normalized().toRotationMatrix();
    pose.translation() = Vector3d(t[0], t[1], t[2]);
    poses.push_back(pose);
  }
  ObjectTrajectory out;
  out.name = fs::path(path).stem().string();
  out.fps = fps;
  out.poses = resampled(poses, js["fps"].get<double>(), fps);
  return out;
}

}  // namespace

Result<ObjectTrajectory> load_object_trajectory(const std::string& path, double units_m,
                                                double fps) {
  if (path.ends_with(".json")) return trajectory_from_json(path, fps);
  FUSION_ASSIGN_OR_RETURN(const BvhMotion bvh, BvhMotion::read(path));
  FUSION_ASSIGN_OR_RETURN(const int root, object_root(bvh, path));
  std::vector<Isometry3d> poses, world;
  for (int f = 0; f < bvh.num_frames(); ++f) {
    bvh.world_transforms(f, &world);
    Isometry3d t = world[static_cast<size_t>(root)];
    t.translation() *= units_m;
    poses.push_back(t);
  }
  if (poses.empty()) return Status::error(ErrorCode::kInvalidArgument, cat(path, ": no frames"));
  ObjectTrajectory out;
  out.name = fs::path(path).stem().string();
  out.fps = fps;
  out.poses = resampled(poses, 1.0 / bvh.frame_time_s(), fps);
  return out;
}

std::array<int, kHandKeypoints> hand_keypoints(bool left) {
  std::array<int, kHandKeypoints> k{};
  k[0] = left ? body::kLeftWrist : body::kRightWrist;
  const int first = left ? body::kLeftIndex1 : body::kRightIndex1;
  for (int j = 0; j < body::kNumHandJoints; ++j) k[static_cast<size_t>(1 + j)] = first + j;
  const int tip = left ? body::kLeftThumbTip : body::kRightThumbTip;
  for (int t = 0; t < 5; ++t) k[static_cast<size_t>(1 + body::kNumHandJoints + t)] = tip + t;
  return k;
}

Result<ObjectCapture> load_object_capture(const std::string& dir,
                                          std::shared_ptr<const body::BodyModel> model,
                                          double fps) {
  ObjectCapture out;
  out.name = fs::path(dir).filename().string();
  if (out.name.empty()) out.name = fs::path(dir).parent_path().filename().string();
  std::string object_file;
  if (fs::is_directory(dir)) {
    for (const auto& e : fs::directory_iterator(dir)) {
      const std::string n = e.path().filename().string();
      if (e.path().extension() == ".bvh" && n != "leftHand.bvh" && n != "rightHand.bvh")
        object_file = e.path().string();
    }
  }
  if (object_file.empty())
    return Status::error(ErrorCode::kNotFound,
                         cat(dir,
                             ": not a ManipNet session (leftHand.bvh, rightHand.bvh and "
                             "<object>.bvh)"));
  FUSION_ASSIGN_OR_RETURN(const BvhMotion left, BvhMotion::read(cat(dir, "/leftHand.bvh")));
  FUSION_ASSIGN_OR_RETURN(const BvhMotion right, BvhMotion::read(cat(dir, "/rightHand.bvh")));
  FUSION_ASSIGN_OR_RETURN(const BvhMotion object, BvhMotion::read(object_file));
  const RetargetParams params{.fps = 0, .units_m = 0};
  FUSION_ASSIGN_OR_RETURN(const Retargeter rl, Retargeter::hand(left, Side::kLeft, model, params,
                                                                cat(dir, "/leftHand.bvh")));
  FUSION_ASSIGN_OR_RETURN(const Retargeter rr, Retargeter::hand(right, Side::kRight, model, params,
                                                                cat(dir, "/rightHand.bvh")));
  if (rl.reflected() != rr.reflected() || std::abs(rl.units_m() - rr.units_m()) > 1e-9)
    return Status::error(ErrorCode::kInvalidArgument,
                         cat(dir, ": the two hands disagree on handedness or units"));
  const int frames = std::min({left.num_frames(), right.num_frames(), object.num_frames()});
  if (frames < 2) return Status::error(ErrorCode::kInvalidArgument, cat(dir, ": no frames"));
  FUSION_ASSIGN_OR_RETURN(const int root, object_root(object, object_file));
  const int lw = left.find("WRIST"), rw = right.find("WRIST");

  // Every source frame, then resampled: object poses and both hands' keypoints.
  std::vector<Isometry3d> poses, w;
  std::vector<std::array<Vector3d, 2 * kHandKeypoints>> hands(static_cast<size_t>(frames));
  body::FkFrame fk;
  for (int f = 0; f < frames; ++f) {
    object.world_transforms(f, &w);
    poses.push_back(rr.to_smplx_world(w[static_cast<size_t>(root)]));
    for (int side = 0; side < 2; ++side) {
      const Retargeter& r = side == 0 ? rl : rr;
      const BvhMotion& bvh = side == 0 ? left : right;
      bvh.world_transforms(f, &w);
      const Vector3d wrist =
          r.to_smplx_world(w[static_cast<size_t>(side == 0 ? lw : rw)]).translation();
      // The hand retarget's pose turns the wrist to its world rotation with every ancestor at
      // rest, so its keypoints hang from the rest wrist: shift them to the captured one.
      body::forward_kinematics(*model, r.pose(f), &fk);
      const auto keys = hand_keypoints(side == 0);
      const Vector3d rest_wrist = fk.positions[static_cast<size_t>(keys[0])].cast<double>();
      for (int k = 0; k < kHandKeypoints; ++k)
        hands[static_cast<size_t>(f)][static_cast<size_t>(side * kHandKeypoints + k)] =
            fk.positions[static_cast<size_t>(keys[static_cast<size_t>(k)])].cast<double>() -
            rest_wrist + wrist;
    }
  }
  const double source_fps = 1.0 / object.frame_time_s();
  out.object.name = fs::path(object_file).stem().string();
  out.object.fps = fps;
  out.object.poses = resampled(poses, source_fps, fps);
  for (const Sample& s : resample_times(frames, source_fps, fps)) {
    std::array<Vector3d, 2 * kHandKeypoints> h;
    for (size_t k = 0; k < h.size(); ++k)
      h[k] =
          (1 - s.w) * hands[static_cast<size_t>(s.a)][k] + s.w * hands[static_cast<size_t>(s.b)][k];
    out.hands.push_back(h);
  }
  return out;
}

Isometry3d place_scene(const ObjectCapture& capture, const ScenePlacement& placement) {
  const auto& h = capture.hands.front();
  const Vector3d left = h[0], right = h[kHandKeypoints];
  Vector3d across = left - right;  // the body's +X
  across.y() = 0;
  const double yaw = std::atan2(across.z(), across.x());  // turns `across` onto +X
  Isometry3d t = Isometry3d::Identity();
  t.linear() = Eigen::AngleAxisd(yaw, Vector3d::UnitY()).toRotationMatrix();
  const Vector3d mid = t.linear() * (0.5 * (left + right));
  t.translation() =
      Vector3d(-mid.x(), placement.hands_height_m - mid.y(), placement.forward_m - mid.z());
  return t;
}

ObjectCapture transformed(const ObjectCapture& capture, const Isometry3d& placement) {
  ObjectCapture out = capture;
  for (auto& p : out.object.poses) p = placement * p;
  for (auto& frame : out.hands)
    for (auto& k : frame) k = placement * k;
  return out;
}

}  // namespace fusion::data
