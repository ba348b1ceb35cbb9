#include "service/body_mesh.h"

#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include "body/skeleton.h"
#include "body/smplx_model.h"

namespace fusion::service {

std::string body_mesh_json(const body::BodyModel& body) {
  const body::SmplxModel* smplx = body.smplx();
  if (smplx == nullptr) return "";
  torch::InferenceMode inference;
  const at::Tensor vertices = body.shaped_vertices().to(at::kFloat).contiguous();
  const at::Tensor faces = smplx->faces.to(at::kLong).contiguous();
  const auto [weight, index] = smplx->weights.to(at::kFloat).topk(4, 1);
  const at::Tensor normalised = (weight / weight.sum(1, true).clamp_min(1e-8)).contiguous();
  const at::Tensor joint_index = index.to(at::kLong).contiguous();
  const auto flat = [](const at::Tensor& t, auto tag) {
    using T = decltype(tag);
    const T* p = t.data_ptr<T>();
    return std::vector<T>(p, p + t.numel());
  };
  nlohmann::json j;
  j["vertices"] = flat(vertices, float{});
  j["faces"] = flat(faces, int64_t{});
  j["skin_index"] = flat(joint_index, int64_t{});
  j["skin_weight"] = flat(normalised, float{});
  std::vector<float> joints;
  std::vector<int> parents;
  for (int k = 0; k < body::kNumJoints; ++k) {
    const Eigen::Vector3f& p = body.rest_positions()[k];
    joints.insert(joints.end(), {p.x(), p.y(), p.z()});
    parents.push_back(body::keypoint_parents()[k]);
  }
  j["joints"] = joints;
  j["parents"] = parents;
  j["height_m"] = body.height_m();
  return j.dump();
}

}  // namespace fusion::service
