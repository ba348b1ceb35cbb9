#include "body/skeleton.h"

#include <string>

namespace fusion::body {

const std::array<std::string_view, kNumKeypoints>& keypoint_names() {
  static constexpr std::array<std::string_view, kNumKeypoints> kNames = {"pelvis",
                                                                         "left_hip",
                                                                         "right_hip",
                                                                         "spine1",
                                                                         "left_knee",
                                                                         "right_knee",
                                                                         "spine2",
                                                                         "left_ankle",
                                                                         "right_ankle",
                                                                         "spine3",
                                                                         "left_foot",
                                                                         "right_foot",
                                                                         "neck",
                                                                         "left_collar",
                                                                         "right_collar",
                                                                         "head",
                                                                         "left_shoulder",
                                                                         "right_shoulder",
                                                                         "left_elbow",
                                                                         "right_elbow",
                                                                         "left_wrist",
                                                                         "right_wrist",
                                                                         "jaw",
                                                                         "left_eye",
                                                                         "right_eye",
                                                                         "left_index1",
                                                                         "left_index2",
                                                                         "left_index3",
                                                                         "left_middle1",
                                                                         "left_middle2",
                                                                         "left_middle3",
                                                                         "left_pinky1",
                                                                         "left_pinky2",
                                                                         "left_pinky3",
                                                                         "left_ring1",
                                                                         "left_ring2",
                                                                         "left_ring3",
                                                                         "left_thumb1",
                                                                         "left_thumb2",
                                                                         "left_thumb3",
                                                                         "right_index1",
                                                                         "right_index2",
                                                                         "right_index3",
                                                                         "right_middle1",
                                                                         "right_middle2",
                                                                         "right_middle3",
                                                                         "right_pinky1",
                                                                         "right_pinky2",
                                                                         "right_pinky3",
                                                                         "right_ring1",
                                                                         "right_ring2",
                                                                         "right_ring3",
                                                                         "right_thumb1",
                                                                         "right_thumb2",
                                                                         "right_thumb3",
                                                                         "left_thumb_tip",
                                                                         "left_index_tip",
                                                                         "left_middle_tip",
                                                                         "left_ring_tip",
                                                                         "left_pinky_tip",
                                                                         "right_thumb_tip",
                                                                         "right_index_tip",
                                                                         "right_middle_tip",
                                                                         "right_ring_tip",
                                                                         "right_pinky_tip"};
  return kNames;
}

const std::array<int, kNumKeypoints>& keypoint_parents() {
  static constexpr std::array<int, kNumKeypoints> kParents = {
      -1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19, 15, 15, 15, 20, 25,
      26, 20, 28, 29, 20, 31, 32, 20, 34, 35, 20, 37, 38, 21, 40, 41, 21, 43, 44, 21, 46, 47, 21,
      49, 50, 21, 52, 53,
      // fingertips: thumb3, index3, middle3, ring3, pinky3 of each hand
      kLeftThumb3, kLeftIndex3, kLeftMiddle3, kLeftRing3, kLeftPinky3, kRightThumb3, kRightIndex3,
      kRightMiddle3, kRightRing3, kRightPinky3};
  return kParents;
}

int find_keypoint(std::string_view name) {
  const auto& names = keypoint_names();
  for (int i = 0; i < kNumKeypoints; ++i)
    if (names[i] == name) return i;
  return -1;
}

const std::array<int, kNumKeypoints>& mirrored_keypoints() {
  static const std::array<int, kNumKeypoints> kMirror = [] {
    std::array<int, kNumKeypoints> mirror{};
    const auto& names = keypoint_names();
    for (int i = 0; i < kNumKeypoints; ++i) {
      std::string name(names[i]);
      if (name.starts_with("left_")) {
        name = "right_" + name.substr(5);
      } else if (name.starts_with("right_")) {
        name = "left_" + name.substr(6);
      }
      mirror[i] = find_keypoint(name);
    }
    return mirror;
  }();
  return kMirror;
}

const std::array<int, kNumKeypoints>& keypoint_depths() {
  static const std::array<int, kNumKeypoints> kDepths = [] {
    std::array<int, kNumKeypoints> depth{};
    const auto& parents = keypoint_parents();
    for (int i = 0; i < kNumKeypoints; ++i) depth[i] = parents[i] < 0 ? 0 : depth[parents[i]] + 1;
    return depth;
  }();
  return kDepths;
}

}  // namespace fusion::body
