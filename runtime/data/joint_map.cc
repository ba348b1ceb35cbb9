#include "data/joint_map.h"

#include <algorithm>
#include <cctype>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/strings.h"

namespace fusion::data {
namespace {

using namespace body;

// Alias stems per SMPL-X joint; sides expand to left<stem>, l<stem>, <stem>l, <stem>left.
struct Aliases {
  int left;  // SMPL-X joint of the left side (the right one is its mirror) or a midline joint
  bool sided;
  std::vector<std::string> stems;
};

const std::vector<Aliases>& alias_table() {
  static const std::vector<Aliases> kTable = {
      {kPelvis, false, {"hips", "pelvis", "hip", "root"}},
      {kLeftHip, true, {"upleg", "upperleg", "thigh", "hip"}},
      {kLeftKnee, true, {"leg", "lowerleg", "knee", "shin", "calf"}},
      {kLeftAnkle, true, {"foot", "ankle"}},
      {kLeftFoot, true, {"toebase", "toe", "toes", "ball"}},
      {kNeck, false, {"neck", "neck1"}},
      {kHead, false, {"head"}},
      {kJaw, false, {"jaw"}},
      {kLeftEye, true, {"eye"}},
      // "LeftShoulder" is the collar in the CMU, Mixamo and LAFAN1 namings (the table for
      // skeletons that have a "Collar" is below).
      {kLeftCollar, true, {"shoulder", "collar", "clavicle"}},
      {kLeftShoulder, true, {"arm", "upperarm"}},
      {kLeftElbow, true, {"forearm", "lowerarm", "elbow"}},
      {kLeftWrist, true, {"hand", "wrist"}},
      {kLeftIndex1, true, {"handindex1", "index1"}},
      {kLeftIndex2, true, {"handindex2", "index2"}},
      {kLeftIndex3, true, {"handindex3", "index3"}},
      {kLeftMiddle1, true, {"handmiddle1", "middle1"}},
      {kLeftMiddle2, true, {"handmiddle2", "middle2"}},
      {kLeftMiddle3, true, {"handmiddle3", "middle3"}},
      {kLeftPinky1, true, {"handpinky1", "pinky1"}},
      {kLeftPinky2, true, {"handpinky2", "pinky2"}},
      {kLeftPinky3, true, {"handpinky3", "pinky3"}},
      {kLeftRing1, true, {"handring1", "ring1"}},
      {kLeftRing2, true, {"handring2", "ring2"}},
      {kLeftRing3, true, {"handring3", "ring3"}},
      {kLeftThumb1, true, {"handthumb1", "thumb1"}},
      {kLeftThumb2, true, {"handthumb2", "thumb2"}},
      {kLeftThumb3, true, {"handthumb3", "thumb3"}},
  };
  return kTable;
}

// The MotionBuilder / Vicon family (Hips, Ab, Chest, LeftCollar, LeftShoulder, LeftElbow,
// LeftWrist, LeftHip, LeftKnee, LeftAnkle, LeftToes): a "Collar" exists, so "Shoulder" is the
// upper arm.
const std::vector<Aliases>& collar_alias_table() {
  static const std::vector<Aliases> kTable = [] {
    std::vector<Aliases> t = alias_table();
    for (Aliases& a : t) {
      if (a.left == kLeftCollar) a.stems = {"collar", "clavicle"};
      if (a.left == kLeftShoulder) a.stems = {"shoulder", "arm", "upperarm"};
    }
    return t;
  }();
  return kTable;
}

std::vector<std::string> sided_names(const std::string& stem, bool left) {
  const std::string s = left ? "left" : "right";
  const std::string c = left ? "l" : "r";
  return {s + stem, c + stem, stem + c, stem + s};
}

// A collar or clavicle joint of its own: then "shoulder" names the upper arm.
bool has_collar_name(const std::string& normalized) {
  for (const char* stem : {"collar", "clavicle"})
    for (const bool left : {true, false})
      for (const auto& n : sided_names(stem, left))
        if (normalized == n) return true;
  return false;
}

std::string naming_of(const BvhMotion& bvh) {
  for (const auto& j : bvh.joints()) {
    if (j.name.starts_with("mixamorig")) return "mixamo";
    if (j.name == "UpperLeg_L" || j.name == "joint_Root") return "bandai-namco";
    if (j.name == "LeftToe") return "lafan1";
    if (j.name == "LeftToeBase" || j.name == "LowerBack") return "cmu";
  }
  for (const auto& j : bvh.joints())
    if (has_collar_name(normalized_joint_name(j.name))) return "motionbuilder";
  return "generic";
}

// Joints on the path from `from` (exclusive) up to `to` (exclusive), bottom first.
std::vector<int> path_between(const BvhMotion& bvh, int from, int to) {
  std::vector<int> path;
  for (int j = bvh.joints()[to].parent; j >= 0 && j != from; j = bvh.joints()[j].parent)
    path.push_back(j);
  std::reverse(path.begin(), path.end());
  return path;
}

Status finish(const BvhMotion& bvh, std::string_view file, JointMap* map) {
  map->spine.clear();
  const int pelvis = map->source[kPelvis];
  const int neck = map->source[kNeck];
  if (pelvis >= 0 && neck >= 0 && bvh.is_ancestor(pelvis, neck))
    map->spine = path_between(bvh, pelvis, neck);
  std::vector<std::string> missing;
  for (int j : required_body_joints())
    if (map->source[j] < 0) missing.emplace_back(keypoint_names()[j]);
  if (pelvis >= 0 && neck >= 0 && map->spine.empty()) missing.emplace_back("spine1..3");
  if (!missing.empty()) {
    std::string list;
    for (const auto& m : missing) list += (list.empty() ? "" : ", ") + m;
    return Status::error(
        ErrorCode::kUnsupported,
        cat(file, ": skeleton not recognised (naming '", map->naming,
            "'): no source joint for SMPL-X ", list, "; give a JSON joint map (--joint-map)"));
  }
  return ok_status();
}

}  // namespace

const std::vector<int>& required_body_joints() {
  static const std::vector<int> kRequired = {
      kPelvis,        kLeftHip,   kRightHip,   kLeftKnee,   kRightKnee,   kLeftAnkle,
      kRightAnkle,    kNeck,      kHead,       kLeftCollar, kRightCollar, kLeftShoulder,
      kRightShoulder, kLeftElbow, kRightElbow, kLeftWrist,  kRightWrist};
  return kRequired;
}

std::string normalized_joint_name(std::string_view name) {
  const size_t colon = name.find_last_of(":|");
  if (colon != std::string_view::npos) name.remove_prefix(colon + 1);
  std::string out;
  for (char c : name) {
    if (c == '_' || c == '-' || c == '.' || c == ' ') continue;
    out.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(c))));
  }
  return out;
}

namespace {

// The name-based guess, not yet checked for completeness.
JointMap guess_names(const BvhMotion& bvh) {
  JointMap map;
  map.naming = naming_of(bvh);
  std::vector<std::string> names;
  for (const auto& j : bvh.joints())
    names.push_back(j.end_site ? "" : normalized_joint_name(j.name));
  // SMPL-X's own names (what fusion-data convert writes) are taken as they are.
  int exact = 0;
  for (int k = 0; k < kNumJoints; ++k) {
    const auto it =
        std::find(names.begin(), names.end(), normalized_joint_name(keypoint_names()[k]));
    map.source[k] = it == names.end() ? -1 : static_cast<int>(it - names.begin());
    exact += map.source[k] >= 0 ? 1 : 0;
  }
  if (exact >= static_cast<int>(required_body_joints().size())) {
    map.naming = "smplx";
    for (int k : {kSpine1, kSpine2, kSpine3}) map.source[k] = -1;  // the spine path covers them
    return map;
  }
  map.source.fill(-1);
  std::vector<bool> used(names.size(), false);
  auto take = [&](const std::vector<std::string>& candidates) {
    for (const auto& c : candidates)
      for (size_t i = 0; i < names.size(); ++i)
        if (!used[i] && names[i] == c) {
          used[i] = true;
          return static_cast<int>(i);
        }
    return -1;
  };
  const auto& mirror = mirrored_keypoints();
  // The table is in priority order, so a stem claimed by an earlier joint ("hip" for the pelvis,
  // "shoulder" for the collar) is not taken again by a later one.
  const auto& table = map.naming == "motionbuilder" ? collar_alias_table() : alias_table();
  for (const Aliases& a : table) {
    if (!a.sided) {
      map.source[a.left] = take(a.stems);
      continue;
    }
    for (const bool left : {true, false}) {
      std::vector<std::string> candidates;
      for (const auto& stem : a.stems)
        for (auto& n : sided_names(stem, left)) candidates.push_back(std::move(n));
      map.source[left ? a.left : mirror[a.left]] = take(candidates);
    }
  }
  return map;
}

}  // namespace

Result<JointMap> guess_joint_map(const BvhMotion& bvh, std::string_view file) {
  JointMap map = guess_names(bvh);
  FUSION_RETURN_IF_ERROR(finish(bvh, file, &map));
  return map;
}

Result<JointMap> load_joint_map(const std::string& json_path, const BvhMotion& bvh,
                                std::string_view file) {
  std::ifstream in(json_path);
  if (!in) return Status::error(ErrorCode::kNotFound, cat("'", json_path, "': cannot open"));
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& e) {
    return Status::error(ErrorCode::kParseError, cat(json_path, ": ", e.what()));
  }
  // The file overrides the name-based guess, so it may complete any skeleton.
  JointMap map = guess_names(bvh);
  map.naming += cat("+", json_path);
  if (!doc.is_object())
    return Status::error(ErrorCode::kParseError, cat(json_path, ": not an object"));
  for (const auto& [key, value] : doc.items()) {
    if (key == "units_m") {
      if (!value.is_number() || value.get<double>() <= 0)
        return Status::error(ErrorCode::kInvalidArgument,
                             cat(json_path, ": 'units_m' must be a positive number"));
      map.units_m = value.get<double>();
    } else if (key != "joints") {
      return Status::error(ErrorCode::kInvalidArgument,
                           cat(json_path, ": unknown key '", key, "' (expected units_m, joints)"));
    }
  }
  if (doc.contains("joints")) {
    const auto& joints = doc["joints"];
    if (!joints.is_object())
      return Status::error(ErrorCode::kParseError, cat(json_path, ": 'joints' must be an object"));
    for (const auto& [key, value] : joints.items()) {
      const int j = find_keypoint(key);
      if (j < 0 || j >= kNumJoints)
        return Status::error(ErrorCode::kInvalidArgument,
                             cat(json_path, ": joints.", key, ": not a SMPL-X joint name"));
      if (j == kSpine1 || j == kSpine2 || j == kSpine3)
        return Status::error(ErrorCode::kInvalidArgument,
                             cat(json_path, ": joints.", key, ": the spine is every joint ",
                                 "between pelvis and neck; map those two instead"));
      if (value.is_null()) {
        map.source[j] = -1;
        continue;
      }
      if (!value.is_string())
        return Status::error(ErrorCode::kInvalidArgument,
                             cat(json_path, ": joints.", key, ": expected a joint name or null"));
      const int s = bvh.find(value.get<std::string>());
      if (s < 0)
        return Status::error(ErrorCode::kNotFound, cat(json_path, ": joints.", key, ": no joint '",
                                                       value.get<std::string>(), "' in ", file));
      map.source[j] = s;
    }
  }
  FUSION_RETURN_IF_ERROR(finish(bvh, file, &map));
  return map;
}

}  // namespace fusion::data
