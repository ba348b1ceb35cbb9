// AMASS-style SMPL-X sequences (.npz, as AMASS, GRAB, ARCTIC and BEAT2 distribute them):
//   poses (N, 165) axis-angle in SMPL-X joint order (N, 156 SMPL+H also read: no jaw and eyes),
//   trans (N, 3), betas (B,), mocap_frame_rate or mocap_framerate (scalar), gender (text).
// Those files are Z up; fusion is Y up: the whole body is turned by -90 degrees about X at this
// boundary and nowhere else.
//
// `trans` is relative to the body's rest pelvis (SMPL-X: pelvis = rest pelvis + trans). The
// default body's pelvis is at the origin, a real SMPL-X model's is not: pass its rest pelvis so
// that a file keeps its place in the world across bodies.
#pragma once

#include <Eigen/Core>
#include <string>

#include "core/status.h"
#include "data/sequence.h"

namespace fusion::data {

struct AmassOptions {
  Eigen::Vector3f pelvis_rest_m = Eigen::Vector3f::Zero();  // model frame of the file's body
  double fps = 30;  // resample to this rate on reading; 0 keeps the file's
};

// Errors name the file and the field.
Result<Sequence> read_amass(const std::string& path, const AmassOptions& options = {});
// Writes poses (N, 165), trans, betas (16 zeros when the sequence has none), gender "neutral",
// mocap_frame_rate, surface_model_type "smplx".
Status write_amass(const Sequence& sequence, const std::string& path,
                   const AmassOptions& options = {});

}  // namespace fusion::data
