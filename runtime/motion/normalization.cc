#include "motion/normalization.h"

#include <ATen/ATen.h>

#include "core/npz.h"
#include "core/strings.h"
#include "motion/features.h"

namespace fusion::motion {

Normalizer::Normalizer(at::Tensor mean, at::Tensor std)
    : mean_(mean.to(at::kFloat).contiguous()),
      std_(std.to(at::kFloat).clamp_min(kMinStd).contiguous()) {
  FUSION_CHECK(mean_.dim() == 1 && std_.sizes() == mean_.sizes(), "mean and std must be (D,)");
}

at::Tensor Normalizer::normalize(const at::Tensor& x) const {
  return (x - mean_.to(x.dtype())) / std_.to(x.dtype());
}

at::Tensor Normalizer::denormalize(const at::Tensor& x) const {
  return x * std_.to(x.dtype()) + mean_.to(x.dtype());
}

Status Normalizer::save(const std::string& path) const {
  NpzArchive npz;
  const int64_t d = dim();
  npz.set("mean",
          NpyArray::from_float({d}, std::span(mean_.data_ptr<float>(), static_cast<size_t>(d))));
  npz.set("std",
          NpyArray::from_float({d}, std::span(std_.data_ptr<float>(), static_cast<size_t>(d))));
  return npz.write(path);
}

Result<Normalizer> Normalizer::load(const std::string& path, int64_t expected_dim) {
  FUSION_ASSIGN_OR_RETURN(const NpzArchive npz, NpzArchive::read(path));
  const std::vector<int64_t> shape = {expected_dim > 0 ? expected_dim : -1};
  const std::string expected = expected_dim > 0 ? cat("(", expected_dim, ",)") : "(D,)";
  FUSION_ASSIGN_OR_RETURN(const NpyArray* mean, npz.get("mean", shape, expected));
  FUSION_ASSIGN_OR_RETURN(const NpyArray* std, npz.get("std", shape, expected));
  if (mean->shape != std->shape) {
    return Status::error(ErrorCode::kInvalidArgument,
                         cat("'", path, "': arrays 'mean' ", mean->shape_string(), " and 'std' ",
                             std->shape_string(), " differ in shape"));
  }
  FUSION_ASSIGN_OR_RETURN(std::vector<float> m, mean->to_float());
  FUSION_ASSIGN_OR_RETURN(std::vector<float> s, std->to_float());
  for (size_t i = 0; i < s.size(); ++i) {
    if (!std::isfinite(m[i]) || !std::isfinite(s[i]) || s[i] <= 0) {
      return Status::error(ErrorCode::kInvalidArgument,
                           cat("'", path, "': dimension ", i, " has mean ", m[i], " and std ", s[i],
                               " (std must be finite and positive)"));
    }
  }
  const auto n = static_cast<int64_t>(m.size());
  return Normalizer(at::from_blob(m.data(), {n}, at::kFloat).clone(),
                    at::from_blob(s.data(), {n}, at::kFloat).clone());
}

at::Tensor feature_std_floor() {
  at::Tensor floor = at::empty({kFeatureDim}, at::kFloat);
  floor.slice(0, kRootVelocity, kRootOrientation).fill_(0.005);
  floor.slice(0, kRootOrientation, kHeading).fill_(0.05);
  // The heading is stated per frame (its 6D entries span [-1, 1] over a turn): a window that
  // turns 90 degrees must encode within a few units, also where training windows barely turn.
  floor.slice(0, kHeading, kLocalRotations).fill_(0.2);
  floor.slice(0, kLocalRotations, kJointPositions).fill_(0.05);
  floor.slice(0, kJointPositions, kContacts).fill_(0.02);
  // The pelvis's own entry is its place in the window: a user who crouches or steps moves it
  // by decimetres.
  floor.slice(0, kJointPositions, kJointPositions + 3).fill_(0.1);
  floor.slice(0, kContacts, kFeatureDim).fill_(0.1);
  return floor;
}

NormalizerFit::NormalizerFit(int64_t dim)
    : dim_(dim), sum_(at::zeros({dim}, at::kDouble)), sum_sq_(at::zeros({dim}, at::kDouble)) {}

void NormalizerFit::add(const at::Tensor& features) {
  FUSION_CHECK(features.size(-1) == dim_, "feature dimension differs from the fit's");
  const auto x = features.detach().reshape({-1, dim_}).to(at::kDouble);
  sum_ += x.sum(0);
  sum_sq_ += (x * x).sum(0);
  count_ += x.size(0);
}

Result<Normalizer> NormalizerFit::finish() const {
  if (count_ == 0) {
    return Status::error(ErrorCode::kFailedPrecondition, "normalisation fit saw no frames");
  }
  const auto mean = sum_ / static_cast<double>(count_);
  const auto var = (sum_sq_ / static_cast<double>(count_) - mean * mean).clamp_min(0);
  at::Tensor std = at::sqrt(var).to(at::kFloat);
  if (dim_ == kFeatureDim) std = at::maximum(std, feature_std_floor());
  return Normalizer(mean, std);
}

}  // namespace fusion::motion
