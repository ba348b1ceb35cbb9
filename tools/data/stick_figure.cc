#include "stick_figure.h"

#include <cmath>
#include <iomanip>
#include <sstream>

#include "body/kinematics.h"
#include "core/rotation.h"

namespace fusion::tools {
namespace {

using namespace body;
using Eigen::Vector3f;

constexpr int kPanelWidth = 240;
constexpr int kBodyHeight = 330;
constexpr int kHandHeight = 170;
constexpr float kBodyScale = 160;  // pixels per metre
constexpr float kHandScale = 420;

const char* colour(int k) {
  const std::string_view name = keypoint_names()[k];
  if (name.starts_with("left")) return "#2f6fd0";
  if (name.starts_with("right")) return "#d0402f";
  return "#555";
}

bool is_hand(int k) { return (k >= kLeftIndex1 && k < kNumJoints) || k >= kNumJoints; }

}  // namespace

std::string stick_figure_svg(const BodyModel& model, const data::Sequence& sequence,
                             const std::vector<int>& frames, const std::string& title) {
  const int width = kPanelWidth * static_cast<int>(frames.size());
  const int height = 30 + kBodyHeight + kHandHeight;
  std::ostringstream svg;
  svg << std::fixed << std::setprecision(1);
  svg << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << width << "\" height=\"" << height
      << "\" viewBox=\"0 0 " << width << " " << height << "\" font-family=\"sans-serif\">\n"
      << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
      << "<text x=\"8\" y=\"18\" font-size=\"12\">" << title << "</text>\n";
  const auto& parents = keypoint_parents();
  FkFrame fk;
  for (size_t i = 0; i < frames.size(); ++i) {
    const Pose& pose = sequence.frames[static_cast<size_t>(frames[i])];
    forward_kinematics(model, pose, &fk);
    // Face the viewer: remove the pelvis's heading about the pelvis.
    const float yaw = heading_angle<float>(fk.rotations[kPelvis]);
    const Eigen::Matrix3f unturn = yaw_matrix<float>(-yaw);
    const Vector3f pelvis = fk.positions[kPelvis];
    std::array<Vector3f, kNumKeypoints> p;
    for (int k = 0; k < kNumKeypoints; ++k) {
      Vector3f v = unturn * (fk.positions[k] - pelvis);
      v.y() += pelvis.y();
      p[k] = v;
    }
    const float x0 = kPanelWidth * (static_cast<float>(i) + 0.5f);
    const float floor_y = 30 + kBodyHeight - 10;
    svg << "<text x=\"" << x0 - 30 << "\" y=\"" << 40 << "\" font-size=\"11\">frame " << frames[i]
        << "</text>\n";
    svg << "<line x1=\"" << x0 - 100 << "\" y1=\"" << floor_y << "\" x2=\"" << x0 + 100
        << "\" y2=\"" << floor_y << "\" stroke=\"#bbb\"/>\n";
    for (int k = 1; k < kNumKeypoints; ++k) {
      const Vector3f& a = p[parents[k]];
      const Vector3f& b = p[k];
      svg << "<line x1=\"" << x0 + a.x() * kBodyScale << "\" y1=\"" << floor_y - a.y() * kBodyScale
          << "\" x2=\"" << x0 + b.x() * kBodyScale << "\" y2=\"" << floor_y - b.y() * kBodyScale
          << "\" stroke=\"" << colour(k) << "\" stroke-width=\"" << (is_hand(k) ? 1 : 3)
          << "\" stroke-linecap=\"round\"/>\n";
    }
    // Hands close up, each around its wrist, seen from the same side.
    const float hy = 30 + kBodyHeight + kHandHeight / 2.0f;
    for (const bool left : {false, true}) {
      const int wrist = left ? kLeftWrist : kRightWrist;
      const float cx = x0 + (left ? 55.0f : -55.0f);
      // Centred on the middle of the hand, wherever it points.
      const int middle = left ? kLeftMiddle1 : kRightMiddle1;
      const Vector3f c = 0.5f * (p[wrist] + p[middle + 2]);
      for (int k = 0; k < kNumKeypoints; ++k) {
        if (!is_hand(k) || (k < kNumJoints && k >= kLeftIndex1 && (k < kRightIndex1) != left))
          continue;
        if (k >= kNumJoints && (k < kRightThumbTip) != left) continue;
        const Vector3f a = p[parents[k]] - c, b = p[k] - c;
        svg << "<line x1=\"" << cx + a.x() * kHandScale << "\" y1=\"" << hy - a.y() * kHandScale
            << "\" x2=\"" << cx + b.x() * kHandScale << "\" y2=\"" << hy - b.y() * kHandScale
            << "\" stroke=\"" << colour(k) << "\" stroke-width=\"2\" stroke-linecap=\"round\"/>\n";
      }
      const Vector3f w = p[wrist] - c;
      svg << "<circle cx=\"" << cx + w.x() * kHandScale << "\" cy=\"" << hy - w.y() * kHandScale
          << "\" r=\"3\" fill=\"#333\"/>\n";
    }
  }
  svg << "<text x=\"8\" y=\"" << height - 8 << "\" font-size=\"10\" fill=\"#777\">"
      << "front view, heading removed; bottom: the hands (wrist dot), " << kHandScale / kBodyScale
      << "x</text>\n</svg>\n";
  return svg.str();
}

}  // namespace fusion::tools
