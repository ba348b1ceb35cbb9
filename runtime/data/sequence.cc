#include "data/sequence.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cctype>
#include <cmath>

#include "core/rotation.h"

namespace fusion::data {
namespace {

using Eigen::Vector3f;

Vector3f slerp_axis_angle(const Vector3f& a, const Vector3f& b, float t) {
  const Eigen::Quaternionf qa(Eigen::AngleAxisf(axis_angle_to_matrix<float>(a)));
  const Eigen::Quaternionf qb(Eigen::AngleAxisf(axis_angle_to_matrix<float>(b)));
  return matrix_to_axis_angle<float>(qa.slerp(t, qb).toRotationMatrix());
}

// Source frame pairs and weights for resampling n frames from `from` to `to` frames per second.
struct Sample {
  int a, b;
  float t;
};
std::vector<Sample> resample_plan(int n, double from, double to) {
  std::vector<Sample> plan;
  if (n == 0) return plan;
  const int out = static_cast<int>(std::floor((n - 1) * to / from + 1e-9)) + 1;
  for (int i = 0; i < out; ++i) {
    const double x = i * from / to;
    const int a = std::min(static_cast<int>(std::floor(x)), n - 1);
    const int b = std::min(a + 1, n - 1);
    plan.push_back({a, b, static_cast<float>(x - a)});
  }
  return plan;
}

}  // namespace

bool hand_file_side(std::string_view filename, Side* side) {
  // The stem must end in "lefthand" or "righthand": "raise-up-left-hand_001" is a body take.
  const size_t dot = filename.rfind('.');
  if (dot != std::string_view::npos) filename = filename.substr(0, dot);
  std::string n;
  for (char c : filename) {
    if (c == '_' || c == '-' || c == ' ') continue;
    n.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(c))));
  }
  const bool left = n.ends_with("lefthand");
  const bool right = n.ends_with("righthand");
  if (!left && !right) return false;
  *side = left ? Side::kLeft : Side::kRight;
  return true;
}

Sequence mirrored(const Sequence& sequence) {
  Sequence out = sequence;
  const auto& mirror = body::mirrored_keypoints();
  for (size_t f = 0; f < sequence.frames.size(); ++f) {
    const body::Pose& in = sequence.frames[f];
    body::Pose& pose = out.frames[f];
    pose.translation = {-in.translation.x(), in.translation.y(), in.translation.z()};
    for (int j = 0; j < body::kNumJoints; ++j)
      pose.axis_angle[mirror[j]] = mirror_axis_angle(in.axis_angle[j]);
  }
  return out;
}

HandClip mirrored(const HandClip& clip) {
  HandClip out = clip;
  out.side = clip.side == Side::kLeft ? Side::kRight : Side::kLeft;
  for (auto& frame : out.frames)
    for (auto& aa : frame) aa = mirror_axis_angle(aa);
  return out;
}

Sequence time_reversed(const Sequence& sequence) {
  Sequence out = sequence;
  std::reverse(out.frames.begin(), out.frames.end());
  return out;
}

HandClip time_reversed(const HandClip& clip) {
  HandClip out = clip;
  std::reverse(out.frames.begin(), out.frames.end());
  return out;
}

Sequence window_of(const Sequence& sequence, int start, int frames) {
  Sequence out = sequence;
  out.frames.clear();
  if (sequence.frames.empty()) return out;
  const int last = sequence.num_frames() - 1;
  for (int f = start; f < start + frames; ++f)
    out.frames.push_back(sequence.frames[static_cast<size_t>(std::clamp(f, 0, last))]);
  return out;
}

namespace {

// Rates this close count as equal: BVH frame times are written rounded (0.0333333).
bool same_rate(double a, double b) { return std::abs(a - b) < 1e-4 * b; }

body::Pose interpolate(const body::Pose& a, const body::Pose& b, float t) {
  body::Pose pose;
  pose.translation = a.translation + t * (b.translation - a.translation);
  for (int j = 0; j < body::kNumJoints; ++j)
    pose.axis_angle[j] = slerp_axis_angle(a.axis_angle[j], b.axis_angle[j], t);
  return pose;
}

HandClip::Fingers interpolate(const HandClip::Fingers& a, const HandClip::Fingers& b, float t) {
  HandClip::Fingers fingers;
  for (int j = 0; j < body::kNumHandJoints; ++j) fingers[j] = slerp_axis_angle(a[j], b[j], t);
  return fingers;
}

// Sequence or HandClip: both have fps and frames.
template <typename Clip>
Clip resampled_clip(const Clip& clip, double fps) {
  Clip out = clip;
  out.fps = fps;
  if (same_rate(clip.fps, fps)) return out;
  out.frames.clear();
  for (const Sample& s : resample_plan(clip.num_frames(), clip.fps, fps))
    out.frames.push_back(interpolate(clip.frames[s.a], clip.frames[s.b], s.t));
  return out;
}

}  // namespace

Sequence resampled(const Sequence& sequence, double fps) { return resampled_clip(sequence, fps); }

HandClip resampled(const HandClip& clip, double fps) { return resampled_clip(clip, fps); }

}  // namespace fusion::data
