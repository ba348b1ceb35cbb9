// Construction of the default body's collision capsules and labelled contact sites from its
// rest keypoints (internal to runtime/body).
#pragma once

#include <array>
#include <vector>

#include "body/body_model.h"

namespace fusion::body {

// Capsules are defined by keypoint pairs and radii, so they need no rest positions.
std::vector<Capsule> make_capsules();
std::vector<ContactSite> make_contact_sites(const std::array<Eigen::Vector3f, kNumKeypoints>& rest);

}  // namespace fusion::body
