// SVG stick figures of SMPL-X motion: each chosen frame drawn from the front (heading removed,
// so the body faces the viewer), with a close-up of both hands below it. Left side blue, right
// side red.
#pragma once

#include <string>
#include <vector>

#include "body/body_model.h"
#include "data/sequence.h"

namespace fusion::tools {

std::string stick_figure_svg(const body::BodyModel& model, const data::Sequence& sequence,
                             const std::vector<int>& frames, const std::string& title);

}  // namespace fusion::tools
