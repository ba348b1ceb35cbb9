// Pieces fusion-make's two applications share: the decoded window as a sequence, and writing a
// result as BVH and AMASS-style .npz.
#pragma once

#include <ATen/core/Tensor.h>

#include <Eigen/Core>
#include <string>
#include <vector>

#include "body/body_model.h"
#include "core/flags.h"
#include "core/status.h"
#include "data/sequence.h"
#include "motion/features.h"

namespace fusion::tools {

// The first window of `d` as a sequence at `fps`.
data::Sequence sequence_of(const motion::Decoded& d, const std::string& name, double fps);

// DIR/<name>.bvh (SMPL-X skeleton) and DIR/<name>.npz (AMASS-style).
Status write_motion(const data::Sequence& seq, const body::BodyModel& model,
                    const std::string& dir);

// DIR/<name>.fsnrec: the motion as a recording of pose frames (30 fps) that the viewer plays
// ("open recording"), with `targets[f]` (the held points, the planned contact sites) drawn as
// markers. positions: (N, 65, 3) keypoints.
Status write_preview(const data::Sequence& seq, const at::Tensor& positions,
                     const std::vector<std::vector<Eigen::Vector3f>>& targets,
                     const std::string& dir);

// fusion-make --object: the object-interaction application (objects.cc).
Status run_objects(const Flags& flags);

}  // namespace fusion::tools
