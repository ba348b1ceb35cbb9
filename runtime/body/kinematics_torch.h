// Batched, differentiable forward kinematics in LibTorch, for training losses and noise
// optimisation. The same maths as kinematics.h.
//
// TorchBody holds the body's rest data as tensors of one dtype on one device (the tensors it is
// used with live there); it is immutable and may be shared between threads. The functions are
// thread-safe.
#pragma once

#include <ATen/core/Tensor.h>
#include <c10/core/Device.h>
#include <c10/core/ScalarType.h>

#include <array>
#include <vector>

#include "body/body_model.h"
#include "body/kinematics.h"

namespace fusion::body {

class TorchBody {
 public:
  explicit TorchBody(const BodyModel& body, c10::ScalarType dtype = c10::kFloat,
                     c10::Device device = c10::kCPU);

  // (65, 3) rest offsets of keypoints from their parents (pelvis: its rest position).
  const at::Tensor& rest_offsets() const { return offsets_; }
  // (65, 3) rest keypoint positions.
  const at::Tensor& rest_positions() const { return rest_; }
  // Contact sites: (S,) int64 carrying keypoint and (S, 3) offsets.
  const at::Tensor& site_joints() const { return site_joints_; }
  const at::Tensor& site_offsets() const { return site_offsets_; }
  c10::ScalarType dtype() const { return dtype_; }

  struct Level {
    at::Tensor joints;        // (n,) int64 keypoints at this depth
    at::Tensor parent_slots;  // (n,) int64 index of each parent within the previous level
  };
  const std::vector<Level>& levels() const { return levels_; }
  // (65,) int64: position of each keypoint in the concatenation of all levels.
  const at::Tensor& level_order() const { return level_order_; }

 private:
  c10::ScalarType dtype_;
  at::Tensor offsets_, rest_, site_joints_, site_offsets_, level_order_;
  std::vector<Level> levels_;
};

struct FkTensors {
  at::Tensor rotations;  // (..., 65, 3, 3) world rotation of each keypoint
  at::Tensor positions;  // (..., 65, 3) world positions, metres
};

// local_rotations (..., 55, 3, 3), translation (..., 3) -> world keypoints. Processes the tree
// one depth level at a time (11 batched steps rather than 65).
FkTensors forward_kinematics(const TorchBody& body, const at::Tensor& local_rotations,
                             const at::Tensor& translation);

// (..., S, 3) world positions of the contact sites.
at::Tensor site_positions(const TorchBody& body, const FkTensors& fk);

// One frame's world keypoints, as the per-frame path holds them.
using Keypoints = std::array<Eigen::Vector3f, kNumKeypoints>;

// Frames of keypoints as one (T, 65, 3) float tensor, the motion metrics' input.
at::Tensor keypoint_tensor(const std::vector<Keypoints>& frames);

// Poses through forward_kinematics (kinematics.h): (T, 65, 3) float world keypoints.
at::Tensor keypoint_tensor(const BodyModel& body, const std::vector<Pose>& poses);

}  // namespace fusion::body
