#include "motion/metrics.h"

#include <ATen/ATen.h>
#include <c10/core/InferenceMode.h>

#include "body/skeleton.h"
#include "core/rotation_torch.h"
#include "motion/features.h"

namespace fusion::motion {

double foot_skating_ratio(const at::Tensor& positions, const SkatingParams& params) {
  const int64_t frames = positions.size(0);
  if (frames < 2) return 0;
  const at::Tensor feet =
      positions.index_select(1, at::tensor({int64_t{body::kLeftFoot}, int64_t{body::kRightFoot}}));
  const at::Tensor low =
      (feet.select(2, 1).slice(0, 0, -1) - params.floor_height_m) < params.max_height_m;
  const at::Tensor step = feet.slice(0, 1) - feet.slice(0, 0, -1);  // (T-1, 2, 3)
  const at::Tensor horizontal =
      (step.select(2, 0).pow(2) + step.select(2, 2).pow(2)).sqrt();  // (T-1, 2)
  const at::Tensor skating = (low & (horizontal > params.min_slide_m)).any(1);
  return skating.to(at::kDouble).sum().item<double>() / static_cast<double>(frames - 1);
}

double position_consistency_m(const body::TorchBody& body, const at::Tensor& features) {
  c10::InferenceMode inference;
  const Decoded d = decode_canonical(body, features.unsqueeze(0));
  const at::Tensor world = d.fk.positions[0].slice(1, 0, body::kNumJoints);  // (T, 55, 3)
  const at::Tensor root = d.fk.rotations[0].select(1, 0);                    // (T, 3, 3)
  // Into each frame's heading frame, relative to the pelvis, as the feature block states them.
  const at::Tensor yaw = heading_angle(root);  // (T,)
  const at::Tensor unturn = yaw_matrix(-yaw);  // (T, 3, 3)
  const at::Tensor relative = world - world.slice(1, 0, 1);
  const at::Tensor local = at::matmul(unturn.unsqueeze(1), relative.unsqueeze(-1)).squeeze(-1);
  const at::Tensor stated =
      features.slice(-1, kJointPositions, kJointPositions + 165).view({-1, 55, 3});
  return (local.slice(1, 1) - stated.slice(1, 1)).norm(2, -1).mean().item<double>();
}

double jitter(const at::Tensor& joints, double fps) {
  if (joints.size(0) < 4) return 0;
  const at::Tensor a = joints.slice(0, 1) - joints.slice(0, 0, -1);
  const at::Tensor b = a.slice(0, 1) - a.slice(0, 0, -1);
  const at::Tensor jerk = (b.slice(0, 1) - b.slice(0, 0, -1)) * (fps * fps * fps);
  return jerk.norm(2, -1).mean().item<double>();
}

ReconstructionErrors reconstruction_errors(const body::TorchBody& body, const at::Tensor& predicted,
                                           const at::Tensor& truth) {
  c10::InferenceMode inference;
  const int64_t joints = body::kNumJoints;
  const at::Tensor p = decode_canonical(body, predicted).fk.positions.slice(-2, 0, joints);
  const at::Tensor q = decode_canonical(body, truth).fk.positions.slice(-2, 0, joints);
  const at::Tensor distance = (p - q).norm(2, -1);  // (B, T, 55)
  const at::Tensor relative = ((p - p.slice(-2, 0, 1)) - (q - q.slice(-2, 0, 1))).norm(2, -1);
  ReconstructionErrors e;
  e.mpjpe_cm = 100 * distance.mean().item<double>();
  e.body_mpjpe_cm = 100 * distance.slice(-1, 0, 22).mean().item<double>();
  e.root_relative_cm = 100 * relative.mean().item<double>();
  e.last_frame_cm = 100 * distance.select(-2, -1).mean().item<double>();
  return e;
}

double skating_ratio(const at::Tensor& positions, double fps, double floor_height_m) {
  const int64_t frames = positions.size(0);
  if (frames < 2) return 0;
  const at::Tensor feet =
      positions.index_select(1, at::tensor({int64_t{body::kLeftFoot}, int64_t{body::kRightFoot}}))
          .to(at::kDouble);
  const at::Tensor height = feet.select(2, 1) - floor_height_m;  // (T, 2)
  const at::Tensor low = (height.slice(0, 0, -1) < kFootLowM) & (height.slice(0, 1) < kFootLowM);
  const at::Tensor step = feet.slice(0, 1) - feet.slice(0, 0, -1);
  const at::Tensor speed = (step.select(2, 0).pow(2) + step.select(2, 2).pow(2)).sqrt() * fps;
  // Centred 5-frame average of the speed (shorter at the ends).
  const at::Tensor padded = at::constant_pad_nd(speed.t().unsqueeze(0), {2, 2}, 0);
  const at::Tensor counts = at::constant_pad_nd(at::ones_like(speed).t().unsqueeze(0), {2, 2}, 0);
  const at::Tensor average =
      (at::avg_pool1d(padded, 5, 1) / at::avg_pool1d(counts, 5, 1)).squeeze(0).t();  // (T - 1, 2)
  const at::Tensor skating = (low & (speed > 0.5) & (average > 0.5)).any(1);
  return skating.to(at::kDouble).sum().item<double>() / static_cast<double>(frames - 1);
}

WindowErrors window_errors(const at::Tensor& predicted, const at::Tensor& truth,
                           const std::vector<int>& observed, double fps) {
  c10::InferenceMode inference;
  const at::Tensor p = predicted.to(at::kDouble), t = truth.to(at::kDouble);
  WindowErrors e;
  if (!observed.empty()) {
    const at::Tensor idx = at::tensor(std::vector<int64_t>(observed.begin(), observed.end()));
    const at::Tensor d = (p.index_select(1, idx) - t.index_select(1, idx)).norm(2, -1) * 100;
    e.avg_error_cm = d.mean().item<double>();
    for (int k = 0; k < 3; ++k) {
      const at::Tensor fail = d > kTrackingThresholdsCm[k];
      e.loc_fail[k] = fail.to(at::kDouble).mean().item<double>();
      e.traj_fail[k] = fail.any().item<bool>();
    }
  }
  const at::Tensor joints_p = p.slice(1, 0, body::kNumJoints),
                   joints_t = t.slice(1, 0, body::kNumJoints);
  e.mpjpe_cm = (joints_p - joints_t).norm(2, -1).mean().item<double>() * 100;
  e.mpjpe_body_cm = (p.slice(1, 0, 22) - t.slice(1, 0, 22)).norm(2, -1).mean().item<double>() * 100;
  const at::Tensor lower =
      at::tensor({int64_t{body::kLeftHip}, int64_t{body::kRightHip}, int64_t{body::kLeftKnee},
                  int64_t{body::kRightKnee}, int64_t{body::kLeftAnkle}, int64_t{body::kRightAnkle},
                  int64_t{body::kLeftFoot}, int64_t{body::kRightFoot}});
  e.mpjpe_lower_cm =
      (p.index_select(1, lower) - t.index_select(1, lower)).norm(2, -1).mean().item<double>() * 100;
  double hands = 0;
  for (const bool left : {true, false}) {
    const int wrist = left ? body::kLeftWrist : body::kRightWrist;
    const int first = left ? body::kLeftIndex1 : body::kRightIndex1;
    const at::Tensor rp =
        p.slice(1, first, first + body::kNumHandJoints) - p.slice(1, wrist, wrist + 1);
    const at::Tensor rt =
        t.slice(1, first, first + body::kNumHandJoints) - t.slice(1, wrist, wrist + 1);
    hands += (rp - rt).norm(2, -1).mean().item<double>() * 50;  // half of the two hands, in cm
  }
  e.mpjpe_hands_cm = hands;
  const at::Tensor vp = (joints_p.slice(0, 1) - joints_p.slice(0, 0, -1)) * fps;
  const at::Tensor vt = (joints_t.slice(0, 1) - joints_t.slice(0, 0, -1)) * fps;
  e.mpjve_cm_s = (vp - vt).norm(2, -1).mean().item<double>() * 100;
  e.jitter = jitter(joints_p, fps);
  e.skating_ratio = skating_ratio(p, fps);
  return e;
}

}  // namespace fusion::motion
