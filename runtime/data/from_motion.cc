#include "data/from_motion.h"

#include "core/rotation.h"

namespace fusion::data {

Sequence sequence_of(const motion::WorldMotion& motion, int64_t b, std::string name, double fps) {
  const bool batched = motion.translation.dim() == 3;
  const at::Tensor rotations =
      (batched ? motion.local_rotations[b] : motion.local_rotations).to(at::kFloat).contiguous();
  const at::Tensor translation =
      (batched ? motion.translation[b] : motion.translation).to(at::kFloat).contiguous();
  const auto r = rotations.accessor<float, 4>();
  const auto t = translation.accessor<float, 2>();
  Sequence s;
  s.name = std::move(name);
  s.fps = fps;
  s.has_hands = true;
  s.frames.reserve(static_cast<size_t>(rotations.size(0)));
  for (int64_t f = 0; f < rotations.size(0); ++f) {
    body::Pose p;
    p.translation = Eigen::Vector3f(t[f][0], t[f][1], t[f][2]);
    for (int j = 0; j < body::kNumJoints; ++j) {
      Eigen::Matrix3f m;
      for (int a = 0; a < 3; ++a)
        for (int c = 0; c < 3; ++c) m(a, c) = r[f][j][a][c];
      p.axis_angle[j] = matrix_to_axis_angle<float>(m);
    }
    s.frames.push_back(p);
  }
  return s;
}

}  // namespace fusion::data
