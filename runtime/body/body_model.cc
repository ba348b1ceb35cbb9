#include "body/body_model.h"

#include <ATen/ATen.h>

#include <limits>

#include "body/contact_sites.h"
#include "core/strings.h"

namespace fusion::body {

BodyModel::BodyModel(const std::array<Eigen::Vector3f, kNumKeypoints>& rest_positions)
    : rest_(rest_positions) {
  const auto& parents = keypoint_parents();
  for (int k = 0; k < kNumKeypoints; ++k) {
    offsets_[k] = parents[k] < 0 ? rest_[k] : Eigen::Vector3f(rest_[k] - rest_[parents[k]]);
  }
  capsules_ = make_capsules();
  sites_ = make_contact_sites(rest_);

  // Height from the lowest foot site to the top of the head.
  float lowest = std::numeric_limits<float>::max(), highest = -lowest;
  for (const auto& site : sites_) {
    const float y = rest_[site.joint].y() + site.offset.y();
    lowest = std::min(lowest, y);
    highest = std::max(highest, y);
  }
  height_m_ = highest - lowest;
  pelvis_height_m_ = rest_[kPelvis].y() - lowest;
}

std::shared_ptr<const BodyModel> BodyModel::default_body() {
  static const std::shared_ptr<const BodyModel> kBody =
      std::make_shared<const BodyModel>(default_rest_positions());
  return kBody;
}

int BodyModel::find_site(std::string_view name) const {
  for (size_t s = 0; s < sites_.size(); ++s)
    if (sites_[s].name == name) return static_cast<int>(s);
  return -1;
}

Result<std::shared_ptr<const BodyModel>> BodyModel::from_smplx(
    std::shared_ptr<const SmplxModel> model, std::span<const float> betas,
    const std::array<int, kNumFingertips>& fingertip_vertices) {
  FUSION_CHECK(model != nullptr, "from_smplx needs a model");
  const int64_t v = model->num_vertices();
  if (static_cast<int64_t>(betas.size()) > model->num_shape_dirs()) {
    return Status::error(ErrorCode::kInvalidArgument,
                         cat("'", model->path, "': ", betas.size(), " betas given, the model has ",
                             model->num_shape_dirs(), " shape directions"));
  }
  for (int f = 0; f < kNumFingertips; ++f) {
    if (fingertip_vertices[f] < 0 || fingertip_vertices[f] >= v) {
      return Status::error(
          ErrorCode::kOutOfRange,
          cat("'", model->path, "': fingertip ", keypoint_names()[kNumJoints + f], " vertex ",
              fingertip_vertices[f], " is not among its ", v, " vertices"));
    }
  }

  // Shape: vertices, then joints by the regressor, then fingertips at their vertices.
  const auto beta_tensor = at::tensor(std::vector<float>(betas.begin(), betas.end()), at::kFloat);
  const auto vertices = body::shaped_vertices(*model, beta_tensor).contiguous();  // (V, 3)
  const auto joints = at::matmul(model->j_regressor, vertices).contiguous();      // (55, 3)
  auto va = vertices.accessor<float, 2>();
  auto ja = joints.accessor<float, 2>();
  std::array<Eigen::Vector3f, kNumKeypoints> rest;
  for (int j = 0; j < kNumJoints; ++j) rest[j] = Eigen::Vector3f(ja[j][0], ja[j][1], ja[j][2]);
  for (int f = 0; f < kNumFingertips; ++f) {
    const int id = fingertip_vertices[f];
    rest[kNumJoints + f] = Eigen::Vector3f(va[id][0], va[id][1], va[id][2]);
  }
  auto body = std::make_shared<BodyModel>(rest);

  // Contact sites: the default body's sites, scaled to this body, snapped to the nearest vertex
  // that the site's joint dominates (any vertex when it dominates none).
  const auto dominant = model->weights.argmax(1);  // (V,)
  auto da = dominant.accessor<int64_t, 1>();
  const auto& defaults = *default_body();
  const float scale = body->height_m() / defaults.height_m();
  const auto& parents = keypoint_parents();
  for (size_t s = 0; s < body->sites_.size(); ++s) {
    ContactSite& site = body->sites_[s];
    const ContactSite& default_site = defaults.contact_sites()[s];
    const Eigen::Vector3f target = rest[site.joint] + scale * default_site.offset;
    const int carrier = site.joint < kNumJoints ? site.joint : parents[site.joint];
    int best = -1, best_any = 0;
    float best_d = std::numeric_limits<float>::max(), best_any_d = best_d;
    for (int64_t i = 0; i < v; ++i) {
      const float d = (Eigen::Vector3f(va[i][0], va[i][1], va[i][2]) - target).squaredNorm();
      if (d < best_any_d) best_any_d = d, best_any = static_cast<int>(i);
      if (da[i] == carrier && d < best_d) best_d = d, best = static_cast<int>(i);
    }
    site.vertex = best >= 0 ? best : best_any;
    site.offset = Eigen::Vector3f(va[site.vertex][0], va[site.vertex][1], va[site.vertex][2]) -
                  rest[site.joint];
  }
  body->smplx_ = std::move(model);
  body->shaped_vertices_ = vertices;
  body->betas_ = beta_tensor;
  return std::shared_ptr<const BodyModel>(std::move(body));
}

}  // namespace fusion::body
