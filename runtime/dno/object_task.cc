#include "dno/object_task.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "body/skeleton.h"
#include "core/strings.h"

namespace fusion::dno {
namespace {

using nlohmann::json;

Status bad(std::string_view source, std::string_view field, std::string_view what) {
  return Status::error(ErrorCode::kInvalidArgument, cat(source, ": ", field, ": ", what));
}

}  // namespace

Result<Grasp> parse_grasp(std::string_view text, std::string_view source) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::parse_error& e) {
    return Status::error(ErrorCode::kInvalidArgument, cat(source, ": not JSON: ", e.what()));
  }
  if (!j.is_object()) return bad(source, "(root)", "expected an object");
  if (!j.contains("frame") || !j["frame"].is_number_integer() || j["frame"].get<int64_t>() < 0)
    return bad(source, "frame", "expected a frame number >= 0");
  if (!j.contains("points") || !j["points"].is_object() || j["points"].empty())
    return bad(source, "points", "expected an object of keypoint name: [x, y, z]");
  Grasp g;
  g.frame = j["frame"].get<int>();
  for (const auto& [name, p] : j["points"].items()) {
    const int k = body::find_keypoint(name);
    if (k < 0)
      return bad(source, cat("points.", name),
                 cat("unknown keypoint (did you mean ", closest_names(name, body::keypoint_names()),
                     "?)"));
    if (!p.is_array() || p.size() != 3 || !std::all_of(p.begin(), p.end(), [](const json& x) {
          return x.is_number() && std::isfinite(x.get<double>());
        }))
      return bad(source, cat("points.", name), "expected 3 finite numbers (metres)");
    g.keypoints.push_back(k);
    g.local.emplace_back(p[0].get<double>(), p[1].get<double>(), p[2].get<double>());
  }
  return g;
}

Result<Grasp> load_grasp(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Status::error(ErrorCode::kNotFound, cat(path, ": cannot open"));
  std::stringstream text;
  text << in.rdbuf();
  return parse_grasp(text.str(), path);
}

std::string grasp_json(const Grasp& grasp) {
  json points = json::object();
  for (size_t i = 0; i < grasp.keypoints.size(); ++i) {
    const Eigen::Vector3d& p = grasp.local[i];
    points[std::string(body::keypoint_names()[static_cast<size_t>(grasp.keypoints[i])])] = {
        p.x(), p.y(), p.z()};
  }
  return json{{"frame", grasp.frame}, {"points", points}}.dump(2);
}

Grasp grasp_from_points(int frame, const std::vector<int>& keypoints,
                        const std::vector<Eigen::Vector3d>& world,
                        const Eigen::Isometry3d& object) {
  Grasp g;
  g.frame = frame;
  g.keypoints = keypoints;
  const Eigen::Isometry3d inverse = object.inverse();
  for (const Eigen::Vector3d& p : world) g.local.push_back(inverse * p);
  return g;
}

std::vector<Eigen::Vector3d> held_positions(const Grasp& grasp, const Eigen::Isometry3d& object) {
  std::vector<Eigen::Vector3d> out;
  for (const Eigen::Vector3d& p : grasp.local) out.push_back(object * p);
  return out;
}

double finger_penetration_m(const body::BodyModel& body,
                            const std::array<Eigen::Vector3f, body::kNumKeypoints>& keypoints,
                            const std::vector<int>& hands) {
  double deepest = 0;
  for (int side : hands) {
    const bool left = side == 0;
    const int wrist = left ? body::kLeftWrist : body::kRightWrist;
    const int elbow = left ? body::kLeftElbow : body::kRightElbow;
    const int first = left ? body::kLeftIndex1 : body::kRightIndex1;
    const int tips = left ? body::kLeftThumbTip : body::kRightThumbTip;
    auto own_arm = [&](int k) {
      return k == wrist || k == elbow || (k >= first && k < first + body::kNumHandJoints) ||
             (k >= tips && k < tips + 5);
    };
    std::vector<int> fingers;
    for (int j = 0; j < body::kNumHandJoints; ++j) fingers.push_back(first + j);
    for (int t = 0; t < 5; ++t) fingers.push_back(tips + t);
    for (int k : fingers) {
      const Eigen::Vector3d x = keypoints[static_cast<size_t>(k)].cast<double>();
      for (const body::Capsule& c : body.capsules()) {
        if (own_arm(c.a) || own_arm(c.b)) continue;
        const Eigen::Vector3d a = keypoints[static_cast<size_t>(c.a)].cast<double>();
        const Eigen::Vector3d ab = keypoints[static_cast<size_t>(c.b)].cast<double>() - a;
        const double t =
            ab.squaredNorm() > 1e-12 ? std::clamp((x - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0) : 0;
        deepest = std::max(deepest, c.radius_m - (x - (a + t * ab)).norm());
      }
    }
  }
  return deepest;
}

Task object_task(const std::vector<Eigen::Isometry3d>& object, const Grasp& grasp,
                 const body::BodyModel& body) {
  const int64_t n = static_cast<int64_t>(object.size());
  const int64_t p = static_cast<int64_t>(grasp.keypoints.size());
  at::Tensor targets = at::zeros({1, n, p, 3});
  at::Tensor mask = at::zeros({1, n, p});
  auto t = targets.accessor<float, 4>();
  auto m = mask.accessor<float, 3>();
  for (int64_t f = std::max<int64_t>(grasp.frame, 0); f < n; ++f) {
    const auto held = held_positions(grasp, object[static_cast<size_t>(f)]);
    for (int64_t k = 0; k < p; ++k) {
      for (int a = 0; a < 3; ++a)
        t[0][f][k][a] = static_cast<float>(held[static_cast<size_t>(k)][a]);
      m[0][f][k] = 1;
    }
  }
  std::vector<Point> points;
  for (int k : grasp.keypoints) points.push_back({Point::kKeypoint, k});
  return {likelihood(),
          decorrelation(),
          foot_skating(),
          foot_height(),
          close(std::move(points), targets, mask),
          penetration(body)};
}

}  // namespace fusion::dno
