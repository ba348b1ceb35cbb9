// SMPL-X sequences as BVH on the SMPL-X skeleton of a body model: joints named as SMPL-X names
// them, the rest (T-)pose as the zero pose, metres, Y up, rotations Zrotation Xrotation
// Yrotation, the pelvis with its world position. Opens in Blender and any BVH player, and reads
// back through guess_joint_map() + Retargeter::body() to the same poses.
#pragma once

#include <string>

#include "body/body_model.h"
#include "core/status.h"
#include "data/sequence.h"

namespace fusion::data {

std::string smplx_bvh_text(const Sequence& sequence, const body::BodyModel& model);
Status write_smplx_bvh(const Sequence& sequence, const body::BodyModel& model,
                       const std::string& path);

}  // namespace fusion::data
