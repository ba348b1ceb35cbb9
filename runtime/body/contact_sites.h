// Construction of the default body's collision capsules and labelled contact sites from its
// rest keypoints (internal to runtime/body).
#pragma once

#include <array>
#include <vector>

#include "body/body_model.h"

namespace fusion::body {

std::vector<Capsule> make_capsules(const std::array<Eigen::Vector3f, kNumKeypoints>& rest);
std::vector<ContactSite> make_contact_sites(const std::array<Eigen::Vector3f, kNumKeypoints>& rest);

}  // namespace fusion::body
