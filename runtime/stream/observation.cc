#include "stream/observation.h"

#include <algorithm>

#include "body/skeleton.h"

namespace fusion::stream {
namespace {

using Eigen::Matrix3f;
using Eigen::Quaternionf;
using Eigen::Vector3f;

constexpr int kFingerJoint0[2] = {body::kLeftIndex1, body::kRightIndex1};

Matrix3f slerp(const Matrix3f& a, const Matrix3f& b, float t) {
  return Quaternionf(a).slerp(t, Quaternionf(b)).toRotationMatrix();
}

}  // namespace

Observation at_model_size(Observation o, const body::BodyModel& body, float scale) {
  if (scale == 1.0f) return o;
  const float inv = 1.0f / scale;
  const Vector3f eye = o.head_rotation * eye_offset(body);
  o.head = (o.head + eye) * inv - eye;
  for (Vector3f& w : o.wrist) w *= inv;
  for (Vector3f& f : o.fingertips) f *= inv;
  return o;
}

Observation extrapolated(const Observation& now, const Observation& before, int64_t to_us) {
  Observation out = now;
  out.time_us = to_us;
  if (before.time_us >= now.time_us || to_us <= now.time_us) return out;
  const float ahead =
      static_cast<float>(to_us - now.time_us) / static_cast<float>(now.time_us - before.time_us);
  const auto on = [&](const Vector3f& p, const Vector3f& q) { return p + ahead * (p - q); };
  const auto turned = [&](const Matrix3f& r, const Matrix3f& q) {
    const Eigen::AngleAxisf step(r * q.transpose());
    return Matrix3f(Eigen::AngleAxisf(ahead * step.angle(), step.axis()) * r);
  };
  const uint32_t both = now.parts & before.parts;
  if (both & kPartHead) {
    out.head = on(now.head, before.head);
    out.head_rotation = turned(now.head_rotation, before.head_rotation);
  }
  for (int side = 0; side < 2; ++side) {
    if (both & wrist_part(side)) {
      out.wrist[side] = on(now.wrist[side], before.wrist[side]);
      out.wrist_rotation[side] = turned(now.wrist_rotation[side], before.wrist_rotation[side]);
    }
    if (both & fingertip_part(side))
      for (int f = 5 * side; f < 5 * side + 5; ++f)
        out.fingertips[f] = on(now.fingertips[f], before.fingertips[f]);
  }
  return out;
}

Observation to_observation(const TrackerInput& in, const body::BodyModel& body, float scale) {
  Observation o;
  o.time_us = in.time_us;
  o.parts = in.parts & (kPartHead | kPartLeftWrist | kPartRightWrist | kPartLeftFingertips |
                        kPartRightFingertips | kPartLeftHandJoints | kPartRightHandJoints);
  if (o.parts & kPartHead) {
    o.head_rotation = head_from_xr(in.view_orientation);
    o.head = in.view_position - o.head_rotation * eye_offset(body);
  }
  for (int side = 0; side < 2; ++side) {
    const bool left = side == 0;
    if (o.parts & wrist_part(side)) {
      o.wrist[side] = in.wrist_position[side];
      o.wrist_rotation[side] = hand_from_xr(in.wrist_orientation[side], left);
    }
    if (o.parts & fingertip_part(side)) {
      for (int f = 0; f < 5; ++f) o.fingertips[5 * side + f] = in.fingertips[5 * side + f];
    }
    if (!(o.parts & hand_joint_part(side))) continue;
    const auto& keypoints = xr_hand_keypoints(left);
    for (int j = 0; j < kNumXrHandJoints; ++j) {
      const int k = keypoints[j];
      if (k < 0) continue;
      const Vector3f p = in.hand_positions[side][j];
      const Matrix3f r = hand_from_xr(in.hand_orientations[side][j], left);
      if (k >= body::kNumJoints) {  // a tip: fills the fingertip when none was sent
        if (!(in.parts & fingertip_part(side))) o.fingertips[k - body::kNumJoints] = p;
      } else if (k == body::kLeftWrist || k == body::kRightWrist) {
        if (!(in.parts & wrist_part(side))) {
          o.wrist[side] = p;
          o.wrist_rotation[side] = r;
        }
      } else {
        o.fingers[side][k - kFingerJoint0[side]] = r;
      }
    }
    o.parts |= wrist_part(side) | fingertip_part(side);
  }
  return at_model_size(o, body, scale);
}

TrackerInput tracker_input(const body::BodyModel& body, const body::FkFrame& fk, uint32_t parts,
                           int64_t time_us, float scale) {
  TrackerInput in;
  in.time_us = time_us;
  in.parts = parts;
  const Matrix3f& head = fk.rotations[body::kHead];
  in.view_position = (fk.positions[body::kHead] + head * eye_offset(body)) * scale;
  in.view_orientation = head_to_xr(head);
  for (int side = 0; side < 2; ++side) {
    const bool left = side == 0;
    const int wrist = left ? body::kLeftWrist : body::kRightWrist;
    in.wrist_position[side] = fk.positions[wrist] * scale;
    in.wrist_orientation[side] = hand_to_xr(fk.rotations[wrist], left);
    for (int f = 0; f < 5; ++f)
      in.fingertips[5 * side + f] = fk.positions[body::kNumJoints + 5 * side + f] * scale;
    const auto& keypoints = xr_hand_keypoints(left);
    for (int j = 0; j < kNumXrHandJoints; ++j) {
      // The palm and metacarpals SMPL-X lacks: halfway to the next joint, the wrist's rotation.
      const int k = keypoints[j] >= 0 ? keypoints[j] : keypoints[j + 1];
      const bool between = keypoints[j] < 0;
      const Vector3f p = between ? 0.5f * (fk.positions[wrist] + fk.positions[k]) : fk.positions[k];
      // A fingertip carries its distal joint's rotation.
      const int rotation_of = between ? wrist : k;
      in.hand_positions[side][j] = p * scale;
      in.hand_orientations[side][j] = hand_to_xr(fk.rotations[rotation_of], left);
    }
  }
  return in;
}

bool ObservationBuffer::push(const Observation& o) {
  if (!buffer_.empty() && o.time_us <= buffer_.back().time_us) return false;
  buffer_.push_back(o);
  while (buffer_.front().time_us < o.time_us - keep_us_) buffer_.pop_front();
  return true;
}

Observation ObservationBuffer::sample(int64_t t, int64_t max_gap_us) const {
  Observation out;
  out.time_us = t;
  if (buffer_.empty()) return out;
  const auto after =
      std::upper_bound(buffer_.begin(), buffer_.end(), t,
                       [](int64_t v, const Observation& o) { return v < o.time_us; });
  // Per part: the nearest observation holding it at or before t, and after t.
  const auto find = [&](uint32_t part, const Observation** a, const Observation** b) {
    *a = *b = nullptr;
    for (auto it = after; it != buffer_.begin();) {
      --it;
      if (t - it->time_us > max_gap_us) break;
      if (it->parts & part) {
        *a = &*it;
        break;
      }
    }
    for (auto it = after; it != buffer_.end(); ++it) {
      if (it->time_us - t > max_gap_us) break;
      if (it->parts & part) {
        *b = &*it;
        break;
      }
    }
  };
  // Interpolation weight of b, or a hold of whichever is there.
  const auto weight = [&](const Observation* a, const Observation* b) -> float {
    if (a != nullptr && b != nullptr) {
      if (b->time_us - a->time_us > max_gap_us) return a->time_us == t ? 0.0f : -1.0f;
      return static_cast<float>(t - a->time_us) / static_cast<float>(b->time_us - a->time_us);
    }
    if (a != nullptr && t - a->time_us <= max_gap_us / 2) return 0.0f;
    if (b != nullptr && b->time_us - t <= max_gap_us / 2) return 1.0f;
    return -1.0f;
  };
  const Observation *a, *b;
  find(kPartHead, &a, &b);
  if (const float w = weight(a, b); w >= 0) {
    const Observation& x = a ? *a : *b;
    const Observation& y = b ? *b : *a;
    out.head = (1 - w) * x.head + w * y.head;
    out.head_rotation = slerp(x.head_rotation, y.head_rotation, w);
    out.parts |= kPartHead;
  }
  for (int side = 0; side < 2; ++side) {
    find(wrist_part(side), &a, &b);
    if (const float w = weight(a, b); w >= 0) {
      const Observation& x = a ? *a : *b;
      const Observation& y = b ? *b : *a;
      out.wrist[side] = (1 - w) * x.wrist[side] + w * y.wrist[side];
      out.wrist_rotation[side] = slerp(x.wrist_rotation[side], y.wrist_rotation[side], w);
      out.parts |= wrist_part(side);
    }
    find(fingertip_part(side), &a, &b);
    if (const float w = weight(a, b); w >= 0) {
      const Observation& x = a ? *a : *b;
      const Observation& y = b ? *b : *a;
      for (int f = 5 * side; f < 5 * side + 5; ++f)
        out.fingertips[f] = (1 - w) * x.fingertips[f] + w * y.fingertips[f];
      out.parts |= fingertip_part(side);
    }
  }
  return out;
}

}  // namespace fusion::stream
