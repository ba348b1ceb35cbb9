// DNO objectives (paper, section 3.5): each a small object with a name; a task is a list of
// them, and a schedule stage weights them by name. All are differentiable in the evaluated
// window and batched over windows (B).
//
//   likelihood    mean z^2: keeps the noise near the prior's typical set
//   decorrelation DNO's regulariser: sum over scales (halving by average pooling) of the
//                 squared mean lag-1 autocorrelation of z along time, per channel
//   foot          squared velocity of ankles and feet, weighted by the predicted contact
//   foot_height   squared height above floor + 8 cm of ankles and feet, same weights
//   smoothness    squared third difference along time (jerk, m per frame^3) of the 55 joints
//   close         L1 distance of chosen keypoints or contact sites to targets, masked per frame
//   orientation   squared Frobenius distance of chosen keypoints' rotations to targets
//   contact       distance between pairs of contact sites at given frames
//   penetration   keypoints inside body capsules (own neighbourhood excluded), squared depth
#pragma once

#include <ATen/core/Tensor.h>

#include <memory>
#include <string>
#include <vector>

#include "body/body_model.h"
#include "body/kinematics_torch.h"
#include "motion/features.h"

namespace fusion::dno {

// The objectives' names, as schedules weight them (spelled here only).
inline constexpr const char* kLikelihood = "likelihood";
inline constexpr const char* kDecorrelation = "decorrelation";
inline constexpr const char* kFoot = "foot";
inline constexpr const char* kFootHeight = "foot_height";
inline constexpr const char* kSmoothness = "smoothness";
inline constexpr const char* kClose = "close";
inline constexpr const char* kOrientation = "orientation";
inline constexpr const char* kContact = "contact";
inline constexpr const char* kPenetration = "penetration";
inline constexpr const char* kObjectiveNames[] = {kLikelihood,  kDecorrelation, kFoot,
                                                  kFootHeight,  kSmoothness,    kClose,
                                                  kOrientation, kContact,       kPenetration};

// One evaluation of the decoded window(s) the objectives score.
struct Evaluation {
  at::Tensor z;             // (B, N, D) the noise being optimised
  at::Tensor features;      // (B, N, 508) denormalised decoded features
  motion::Decoded decoded;  // canonical-frame motion and keypoints (B, N, 65, ...)
  at::Tensor sites;         // (B, N, S, 3) contact-site positions, when a task needs them
};

class Objective {
 public:
  virtual ~Objective() = default;
  virtual std::string name() const = 0;
  virtual bool needs_sites() const { return false; }
  // Scalar, mean over windows.
  virtual at::Tensor loss(const Evaluation& e) const = 0;
};

using Task = std::vector<std::shared_ptr<const Objective>>;

std::shared_ptr<const Objective> likelihood();
std::shared_ptr<const Objective> decorrelation();
std::shared_ptr<const Objective> foot_skating();
std::shared_ptr<const Objective> foot_height(double floor_height_m = 0.0);
std::shared_ptr<const Objective> smoothness();

// Where a position target sits: a keypoint (joint or fingertip) or a contact site.
struct Point {
  enum Kind { kKeypoint, kSite } kind = kKeypoint;
  int index = 0;
};
// targets (B, N, P, 3) canonical frame; mask (B, N, P) 1 where a target holds.
std::shared_ptr<const Objective> close(std::vector<Point> points, at::Tensor targets,
                                       at::Tensor mask);
// keypoints (P,); targets (B, N, P, 3, 3) world rotations; mask (B, N, P).
std::shared_ptr<const Objective> orientation(std::vector<int> keypoints, at::Tensor targets,
                                             at::Tensor mask);
// (site a, site b, frame) triples, in every window of the batch or (window >= 0) in one.
struct ContactPair {
  int a = 0, b = 0, frame = 0;
  int window = -1;
};
std::shared_ptr<const Objective> contact(std::vector<ContactPair> pairs);
std::shared_ptr<const Objective> penetration(const body::BodyModel& model);

}  // namespace fusion::dno
