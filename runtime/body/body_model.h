// The body that kinematics, features and tasks work with: rest-pose joint and fingertip
// positions on the SMPL-X tree, labelled contact sites and collision capsules, and, when the user
// gave a SMPL-X file, its shaped mesh.
//
// BodyModel is immutable after construction and safe to share between threads.
#pragma once

#include <ATen/core/Tensor.h>

#include <Eigen/Core>
#include <array>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "body/skeleton.h"
#include "body/smplx_model.h"
#include "core/status.h"

namespace fusion::body {

// A labelled point on the body surface, carried rigidly by one joint.
struct ContactSite {
  std::string name;        // semantic label: "right_palm", "left_biceps", "right_elbow_inside"
  int joint = 0;           // keypoint whose frame carries the site (a joint or a fingertip)
  Eigen::Vector3f offset;  // from that keypoint at rest, model frame, metres
  int vertex = -1;         // vertex id on a loaded SMPL-X mesh; -1 on the default body
};

// A capsule around the segment from keypoint `a` to keypoint `b` (or a sphere when a == b),
// used for self-penetration tests and to place contact sites on the default body.
struct Capsule {
  std::string name;
  int a = 0;
  int b = 0;
  float radius_m = 0;
};

class BodyModel {
 public:
  // The default body: bone lengths of an average adult derived from the shipped captures
  // (see runtime/body/README.md), no licensed file needed. Built once; thread-safe.
  static std::shared_ptr<const BodyModel> default_body();

  // A body from a user's SMPL-X model: joints regressed from the shaped mesh, fingertips at the
  // given vertices, contact sites snapped to the nearest vertex of the default body's sites.
  // betas (B,) with B <= the model's shape dirs.
  static Result<std::shared_ptr<const BodyModel>> from_smplx(
      std::shared_ptr<const SmplxModel> model, std::span<const float> betas,
      const std::array<int, kNumFingertips>& fingertip_vertices = kSmplxFingertipVertices);

  // Builds a body from rest keypoint positions (joints then fingertips), in the model frame.
  // Contact sites are placed on capsules around the bones.
  explicit BodyModel(const std::array<Eigen::Vector3f, kNumKeypoints>& rest_positions);

  // (65, 3) rest-pose (T-pose) keypoint positions, model frame, metres.
  const std::array<Eigen::Vector3f, kNumKeypoints>& rest_positions() const { return rest_; }
  // (65, 3) rest offset of each keypoint from its parent; the pelvis's is its rest position.
  const std::array<Eigen::Vector3f, kNumKeypoints>& rest_offsets() const { return offsets_; }
  const std::vector<ContactSite>& contact_sites() const { return sites_; }
  const std::vector<Capsule>& capsules() const { return capsules_; }
  // Index into contact_sites() of the site called `name`, or -1.
  int find_site(std::string_view name) const;

  // Standing height at rest (top of the head capsule to the lowest foot point), metres.
  float height_m() const { return height_m_; }
  // Height of the lowest foot keypoint below the pelvis joint at rest, metres (> 0).
  float pelvis_height_m() const { return pelvis_height_m_; }

  // The SMPL-X model this body came from, or null for the default body.
  const SmplxModel* smplx() const { return smplx_.get(); }
  // (V, 3) float shaped rest vertices when smplx() is set, undefined otherwise.
  const at::Tensor& shaped_vertices() const { return shaped_vertices_; }
  // (B,) float betas used for shaped_vertices().
  const at::Tensor& betas() const { return betas_; }

 private:
  std::array<Eigen::Vector3f, kNumKeypoints> rest_;
  std::array<Eigen::Vector3f, kNumKeypoints> offsets_;
  std::vector<ContactSite> sites_;
  std::vector<Capsule> capsules_;
  float height_m_ = 0;
  float pelvis_height_m_ = 0;
  std::shared_ptr<const SmplxModel> smplx_;
  at::Tensor shaped_vertices_;
  at::Tensor betas_;
};

// The default body's rest keypoints, as derived from the shipped data (default_body_data.cc).
const std::array<Eigen::Vector3f, kNumKeypoints>& default_rest_positions();

}  // namespace fusion::body
