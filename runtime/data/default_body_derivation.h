// How the default body's rest skeleton is derived from the shipped captures (Bandai-Namco body
// BVH in centimetres, ManipNet hand BVH in decimetres). tools/fusion-derive-body runs it and writes
// runtime/body/default_body_data.cc; a test re-runs it and compares. The steps are described in
// runtime/body/README.md.
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>

#include "body/skeleton.h"
#include "core/status.h"

namespace fusion::data {

struct DefaultBodyDerivation {
  std::array<Eigen::Vector3f, body::kNumKeypoints> rest_positions;  // model frame, metres
  std::string report;  // the measured quantities, one per line
};

struct DefaultBodyDerivationParams {
  std::string bandai_dir;    // unpacked bandai2-bvh: holds data/*.bvh
  std::string manipnet_dir;  // unpacked manipnet-hands: holds <object>/{left,right}Hand.bvh
  int max_body_takes = 40;   // takes read, in sorted file-name order
};

Result<DefaultBodyDerivation> derive_default_body(const DefaultBodyDerivationParams& params);

// C++ source for runtime/body/default_body_data.cc holding the derived positions.
std::string default_body_source(const DefaultBodyDerivation& derivation,
                                const std::string& command);

}  // namespace fusion::data
