// One body motion file as a Sequence, whatever it is: a BVH of a recognised skeleton (or with a
// JSON joint map), retargeted onto the body, or an AMASS-style .npz. For the tools that take a
// user's file (fusion-data convert and render, fusion-replay --source).
#pragma once

#include <memory>
#include <string>
#include <string_view>

#include "body/body_model.h"
#include "core/status.h"
#include "data/retarget.h"
#include "data/sequence.h"

namespace fusion::data {

struct MotionFileOptions {
  std::string joint_map;  // a JSON joint map; empty: guessed from the joint names
  double fps = 30;        // of the result
  UpAxis up = UpAxis::kDetect;
};

// The file at `path` (.bvh or .npz; anything else is refused by name).
Result<Sequence> load_motion(const std::string& path, std::shared_ptr<const body::BodyModel> body,
                             const MotionFileOptions& options = {});

// BVH text (an archive's member), called `name` in errors and in the sequence.
Result<Sequence> parse_bvh_motion(std::string_view text, const std::string& name,
                                  std::shared_ptr<const body::BodyModel> body,
                                  const MotionFileOptions& options = {});

}  // namespace fusion::data
