#include "data/bvh_export.h"

#include <fstream>
#include <iomanip>
#include <sstream>
#include <vector>

#include "core/rotation.h"
#include "core/strings.h"

namespace fusion::data {
namespace {

using namespace body;
using Eigen::Vector3f;

void write_joint(std::ostream& out, const BodyModel& model,
                 const std::vector<std::vector<int>>& kids, int k, int depth) {
  const std::string pad(static_cast<size_t>(depth), '\t');
  const auto& names = keypoint_names();
  const Vector3f& offset = model.rest_offsets()[k];
  if (k >= kNumJoints) {  // a fingertip
    out << pad << "End Site\n"
        << pad << "{\n"
        << pad << "\tOFFSET " << offset.x() << " " << offset.y() << " " << offset.z() << "\n"
        << pad << "}\n";
    return;
  }
  out << pad << (k == 0 ? "ROOT " : "JOINT ") << names[k] << "\n" << pad << "{\n";
  const Vector3f o = k == 0 ? model.rest_positions()[0] : offset;
  out << pad << "\tOFFSET " << o.x() << " " << o.y() << " " << o.z() << "\n";
  out << pad << "\tCHANNELS " << (k == 0 ? "6 Xposition Yposition Zposition " : "3 ")
      << "Zrotation Xrotation Yrotation\n";
  if (kids[k].empty()) {
    // Chain ends (head, jaw, eyes, feet): an End Site continuing the joint's own bone.
    const Vector3f tip = 0.5f * offset;
    out << pad << "\tEnd Site\n"
        << pad << "\t{\n"
        << pad << "\t\tOFFSET " << tip.x() << " " << tip.y() << " " << tip.z() << "\n"
        << pad << "\t}\n";
  }
  for (int c : kids[k]) write_joint(out, model, kids, c, depth + 1);
  out << pad << "}\n";
}

}  // namespace

std::string smplx_bvh_text(const Sequence& sequence, const BodyModel& model) {
  std::vector<std::vector<int>> kids(kNumKeypoints);
  const auto& parents = keypoint_parents();
  for (int k = 1; k < kNumKeypoints; ++k) kids[parents[k]].push_back(k);
  std::ostringstream out;
  out << std::setprecision(7);
  out << "HIERARCHY\n";
  write_joint(out, model, kids, 0, 0);
  out << "MOTION\nFrames: " << sequence.num_frames() << "\nFrame Time: " << std::setprecision(9)
      << 1.0 / sequence.fps << std::setprecision(7) << "\n";
  // Joints in the order the hierarchy declared them (depth first).
  std::vector<int> order;
  std::vector<int> stack = {0};
  while (!stack.empty()) {
    const int k = stack.back();
    stack.pop_back();
    if (k >= kNumJoints) continue;
    order.push_back(k);
    for (auto it = kids[k].rbegin(); it != kids[k].rend(); ++it) stack.push_back(*it);
  }
  constexpr double kDegrees = 180.0 / M_PI;
  for (const Pose& pose : sequence.frames) {
    const Vector3f root = model.rest_positions()[0] + pose.translation;
    out << root.x() << " " << root.y() << " " << root.z();
    for (int j : order) {
      const Eigen::Matrix3d r = axis_angle_to_matrix<float>(pose.axis_angle[j]).cast<double>();
      const Eigen::Vector3d zxy = r.eulerAngles(2, 0, 1) * kDegrees;  // R = Rz Rx Ry
      out << " " << zxy.x() << " " << zxy.y() << " " << zxy.z();
    }
    out << "\n";
  }
  return out.str();
}

Status write_smplx_bvh(const Sequence& sequence, const BodyModel& model, const std::string& path) {
  std::ofstream file(path);
  if (!file) return Status::error(ErrorCode::kIoError, cat("'", path, "': cannot write"));
  file << smplx_bvh_text(sequence, model);
  if (!file) return Status::error(ErrorCode::kIoError, cat("'", path, "': write failed"));
  return ok_status();
}

}  // namespace fusion::data
