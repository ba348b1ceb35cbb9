#include "dno/tasks.h"

#include <ATen/ATen.h>

#include "body/skeleton.h"
#include "core/strings.h"

namespace fusion::dno {

using namespace body;

const std::vector<std::string>& task_names() {
  static const std::vector<std::string> kNames = {"pelvis",      "head",       "left_wrist",
                                                  "right_wrist", "left_foot",  "right_foot",
                                                  "all_joints",  "fingertips", "vr"};
  return kNames;
}

Result<TaskSpec> task_spec(const std::string& name) {
  TaskSpec s;
  s.name = name;
  if (name == "all_joints") {
    for (int j = 0; j < kNumJoints; ++j) s.positions.push_back(j);
  } else if (name == "fingertips") {
    for (int f = 0; f < kNumFingertips; ++f) s.positions.push_back(kNumJoints + f);
  } else if (name == "vr") {
    s.positions = {kHead, kLeftWrist, kRightWrist};
    for (int f = 0; f < kNumFingertips; ++f) s.positions.push_back(kNumJoints + f);
    s.orientations = {kHead, kLeftWrist, kRightWrist};
  } else {
    const int k = find_keypoint(name);
    const bool allowed = name == "pelvis" || name == "head" || name == "left_wrist" ||
                         name == "right_wrist" || name == "left_foot" || name == "right_foot";
    if (k < 0 || !allowed) {
      std::string list;
      for (const auto& n : task_names()) list += (list.empty() ? "" : ", ") + n;
      return Status::error(ErrorCode::kInvalidArgument,
                           cat("unknown task '", name, "' (expected one of ", list, ")"));
    }
    s.positions = {k};
  }
  return s;
}

Task make_task(const TaskSpec& spec, const motion::Decoded& truth) {
  Task task = {likelihood(), decorrelation(), foot_skating(), foot_height(), smoothness()};
  const at::Tensor& p = truth.fk.positions;  // (B, N, 65, 3)
  if (!spec.positions.empty()) {
    std::vector<Point> points;
    for (int k : spec.positions) points.push_back({Point::kKeypoint, k});
    const at::Tensor index =
        at::tensor(std::vector<int64_t>(spec.positions.begin(), spec.positions.end()));
    const at::Tensor targets = p.index_select(-2, index).detach();
    task.push_back(
        close(points, targets, at::ones(targets.sizes().slice(0, 3), targets.options())));
  }
  if (!spec.orientations.empty()) {
    const at::Tensor index =
        at::tensor(std::vector<int64_t>(spec.orientations.begin(), spec.orientations.end()));
    const at::Tensor targets = truth.fk.rotations.index_select(-3, index).detach();
    task.push_back(orientation(spec.orientations, targets,
                               at::ones(targets.sizes().slice(0, 3), targets.options())));
  }
  return task;
}

}  // namespace fusion::dno
