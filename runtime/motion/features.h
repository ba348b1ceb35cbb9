// The paper's 508-D per-frame motion feature (section 3.2), encoded from world-space SMPL-X
// motion and decoded back, batched over leading dimensions and differentiable in LibTorch.
//
// A window is canonicalised to its first frame: heading (yaw about +Y) removed and the pelvis's
// ground point moved to the origin; the Canonicalization returned by encode() puts it back.
// Per frame, in order:
//   [0:3)     root velocity: previous frame's root rotation, transposed, times the translation
//             difference (zero at frame 0)
//   [3:9)     root orientation without heading, 6D
//   [9:15)    heading in the window's canonical frame, 6D (identity at frame 0)
//   [15:339)  local rotations of joints 1..54, 6D
//   [339:504) joint positions: joints 1..54 relative to the pelvis in the frame's heading frame;
//             entry 0 holds the pelvis's own position in the window's canonical frame
//   [504:508) contacts of left/right ankle and left/right foot, 0 or 1
//
// The paper's layout integrates the root from velocities and heading changes; here the root's
// heading and position are stated per frame in the window's frame (as DART and CAMDM do), so a
// denoiser's error on one frame stays on that frame instead of accumulating over the window
// (at t = 100 the integrated path was 5 of a prediction's 8.4 cm body error). The velocity
// block is kept as a redundant feature; decode() reads the root from the heading and the pelvis
// entry.
// Functions are pure and thread-safe.
#pragma once

#include <ATen/core/Tensor.h>

#include "body/kinematics_torch.h"

namespace fusion::motion {

inline constexpr int kFeatureDim = 508;
inline constexpr int kRootVelocity = 0;
inline constexpr int kRootOrientation = 3;
inline constexpr int kHeading = 9;
inline constexpr int kLocalRotations = 15;
inline constexpr int kJointPositions = 339;
inline constexpr int kContacts = 504;

// World-space SMPL-X motion.
struct WorldMotion {
  at::Tensor translation;      // (..., T, 3) SMPL-X `transl`, world, metres
  at::Tensor local_rotations;  // (..., T, 55, 3, 3) local joint rotations; [0] is global
};

// Where a canonical window sits in the world.
struct Canonicalization {
  at::Tensor yaw;     // (...,) heading of the first frame, radians
  at::Tensor origin;  // (..., 3) ground point under the first frame's pelvis (y = floor height)
};

struct FeatureParams {
  double floor_height_m = 0.0;           // world height of the floor
  double contact_speed_m = 0.01;         // per frame: slower than this may be a contact
  double ankle_contact_height_m = 0.12;  // ankles below this (above the floor) may be in contact
  double foot_contact_height_m = 0.08;   // feet (toe joints) below this may be in contact
};

struct Encoded {
  at::Tensor features;  // (..., T, 508)
  Canonicalization canonicalization;
};

// World motion -> features. T >= 2.
Encoded encode(const body::TorchBody& body, const WorldMotion& motion,
               const FeatureParams& params = {});

struct Decoded {
  WorldMotion motion;  // world frame
  body::FkTensors fk;  // (..., T, 65, ...) world keypoints of the decoded motion
};

// Features -> world motion: rotations from 6D (Gram-Schmidt), the root's heading and position
// from each frame's heading and pelvis entry, then forward kinematics.
Decoded decode(const body::TorchBody& body, const at::Tensor& features,
               const Canonicalization& canonicalization);

// Decode into the canonical frame (yaw 0, origin at the floor under the first pelvis).
Decoded decode_canonical(const body::TorchBody& body, const at::Tensor& features,
                         double floor_height_m = 0.0);

// Sub-windows of canonical windows (B, N, 508), each canonical again at its own first frame:
// window b's frames [offsets[b], offsets[b] + frames) decoded to the world, encoded again, with
// the contacts as they were. (B, frames, 508). Offsets (B,) int64 in [0, N - frames].
at::Tensor crop_windows(const body::TorchBody& body, const at::Tensor& features,
                        const at::Tensor& offsets, int64_t frames);

}  // namespace fusion::motion
