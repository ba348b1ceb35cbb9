// BVH motion capture files: any hierarchy, channels in any order and count, End Sites, frame time.
// Values are kept as read (the file's units, degrees); the accessors turn them into local
// transforms. Retargeting onto the SMPL-X tree lives elsewhere in this module.
// Immutable after reading; thread-compatible.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"

namespace fusion::data {

enum class BvhChannel { kXposition, kYposition, kZposition, kXrotation, kYrotation, kZrotation };

struct BvhJoint {
  std::string name;                  // "End Site" children get "<parent>_end"
  int parent = -1;                   // index into BvhMotion::joints, -1 for a root
  Eigen::Vector3d offset;            // in the parent's frame, file units
  std::vector<BvhChannel> channels;  // in file order; empty for End Sites
  int first_channel = 0;             // column of channels[0] in each motion row
  bool end_site = false;
};

class BvhMotion {
 public:
  // Reads a file; errors name the file and the line.
  static Result<BvhMotion> read(const std::string& path);
  // Parses BVH text; `name` stands for the file in errors.
  static Result<BvhMotion> parse(std::string_view text, std::string_view name);

  const std::vector<BvhJoint>& joints() const { return joints_; }
  int num_frames() const { return num_frames_; }
  int num_channels() const { return num_channels_; }
  double frame_time_s() const { return frame_time_s_; }
  // What was read but looked wrong (a Frames: count that disagrees with the rows), for the
  // caller to log; empty for a clean file.
  const std::vector<std::string>& warnings() const { return warnings_; }
  // Index of the joint called `name`, or -1.
  int find(std::string_view name) const;
  // Whether `ancestor` is on the path from `joint` up to its root (a joint is not its own).
  bool is_ancestor(int ancestor, int joint) const;

  // Channel value of `frame`, in file units and degrees.
  double value(int frame, int column) const {
    return values_[static_cast<size_t>(frame) * num_channels_ + column];
  }

  // Local rotation of `joint` at `frame`: the product of its rotation channels in file order
  // (for "Zrotation Xrotation Yrotation", Rz * Rx * Ry); identity without rotation channels.
  Eigen::Matrix3d local_rotation(int frame, int joint) const;
  // Local translation: the position channels where the joint has them, its OFFSET otherwise.
  Eigen::Vector3d local_translation(int frame, int joint) const;
  // World transforms of all joints at `frame` (resized to joints().size()).
  void world_transforms(int frame, std::vector<Eigen::Isometry3d>* out) const;

 private:
  std::vector<BvhJoint> joints_;
  int num_frames_ = 0;
  int num_channels_ = 0;
  double frame_time_s_ = 0;
  std::vector<double> values_;  // (num_frames, num_channels), row-major
  std::vector<std::string> warnings_;
};

}  // namespace fusion::data
