// Per-dimension feature normalisation: x' = (x - mean) / std, with statistics from the training
// split, stored with the model as an .npz ("mean", "std", both (D,) float32).
//
// Normalizer is immutable after fit/load and may be shared between threads; NormalizerFit
// accumulates statistics on one thread.
#pragma once

#include <ATen/core/Tensor.h>

#include <string>

#include "core/status.h"

namespace fusion::motion {

class Normalizer {
 public:
  // Dimensions whose standard deviation is below this are scaled by it instead (constant
  // features such as the frame-0 velocity would otherwise blow up).
  static constexpr double kMinStd = 1e-4;

  Normalizer() = default;
  // mean, std: (D,) float.
  Normalizer(at::Tensor mean, at::Tensor std);

  // (..., D) -> (..., D), any float dtype.
  at::Tensor normalize(const at::Tensor& x) const;
  at::Tensor denormalize(const at::Tensor& x) const;

  const at::Tensor& mean() const { return mean_; }
  const at::Tensor& std() const { return std_; }
  int64_t dim() const { return mean_.defined() ? mean_.size(0) : 0; }

  Status save(const std::string& path) const;
  // Errors name the file and the array; D must match `expected_dim` when it is > 0.
  static Result<Normalizer> load(const std::string& path, int64_t expected_dim = 0);

 private:
  at::Tensor mean_;  // (D,) float32
  at::Tensor std_;   // (D,) float32, >= kMinStd
};

// The smallest scale each block of the 508-D motion feature is normalised by, from the block's
// physical range rather than the training set's accident (features that hardly vary in the
// training captures, such as collar and toe rotations, vary a little in other people's, and
// divided by a 1e-4 spread they reach thousands): root velocity 5 mm a frame, 6D rotation
// entries 0.05 (about 3 degrees), the per-frame heading's 6D entries 0.2 (a turn the training
// windows lack still encodes within a few units), joint positions 2 cm and the pelvis's own
// place 10 cm, contacts 0.1. (508,) float32.
at::Tensor feature_std_floor();

// Accumulates mean and standard deviation over batches of (..., D) features, in float64.
class NormalizerFit {
 public:
  explicit NormalizerFit(int64_t dim);
  void add(const at::Tensor& features);
  int64_t count() const { return count_; }
  // Fails when nothing was added. A fit of the 508-D motion feature floors each dimension's
  // standard deviation at feature_std_floor().
  Result<Normalizer> finish() const;

 private:
  int64_t dim_;
  int64_t count_ = 0;
  at::Tensor sum_, sum_sq_;  // (D,) float64
};

}  // namespace fusion::motion
