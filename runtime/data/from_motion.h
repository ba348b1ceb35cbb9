// A decoded motion (motion::WorldMotion, what the prior's features decode to) as a Sequence,
// for everything that writes or replays a sample, a plan's result or a dataset window.
#pragma once

#include <cstdint>
#include <string>

#include "data/sequence.h"
#include "motion/features.h"

namespace fusion::data {

// Window `b` of `motion` (translation (B, T, 3), local rotations (B, T, 55, 3, 3); or one window,
// (T, 3) and (T, 55, 3, 3), with b 0): every frame's pose, fingers included (has_hands).
Sequence sequence_of(const motion::WorldMotion& motion, int64_t b, std::string name,
                     double fps = 30);

}  // namespace fusion::data
