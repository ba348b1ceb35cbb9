#include "data/joint_map.h"

#include <gtest/gtest.h>

#include <fstream>

#include "support/bvh_text.h"
#include "support/temp_dir.h"

namespace fusion::data {
namespace {

using namespace body;
using testing::TestJoint;

// A body skeleton in a given naming: (name, parent name) in depth-first order.
std::vector<TestJoint> skeleton(const std::vector<std::pair<std::string, std::string>>& names) {
  std::vector<TestJoint> joints;
  for (const auto& [name, parent] : names) {
    int p = -1;
    for (size_t i = 0; i < joints.size(); ++i)
      if (joints[i].name == parent) p = static_cast<int>(i);
    joints.push_back({name, p, {0, p < 0 ? 0.0 : 10.0, 0}});
  }
  return joints;
}

BvhMotion parse(const std::vector<TestJoint>& joints) {
  std::vector<double> frame(3 + 3 * joints.size(), 0.0);
  auto bvh = BvhMotion::parse(testing::bvh_text(joints, {frame}), "test.bvh");
  EXPECT_TRUE(bvh.ok()) << bvh.status().to_string();
  return *bvh;
}

std::vector<std::pair<std::string, std::string>> cmu_names(const std::string& prefix,
                                                           bool three_spine, const std::string& toe,
                                                           bool fingers = false) {
  const std::string p = prefix;
  std::vector<std::pair<std::string, std::string>> n = {{p + "Hips", ""}};
  std::string top = p + "Hips";
  for (const char* s : three_spine ? std::vector<const char*>{"Spine", "Spine1", "Spine2"}
                                   : std::vector<const char*>{"Spine", "Spine1"}) {
    n.push_back({p + s, top});
    top = p + s;
  }
  n.push_back({p + "Neck", top});
  n.push_back({p + "Head", p + "Neck"});
  for (const char* side : {"Left", "Right"}) {
    const std::string s = p + side;
    n.push_back({s + "Shoulder", top});
    n.push_back({s + "Arm", s + "Shoulder"});
    n.push_back({s + "ForeArm", s + "Arm"});
    n.push_back({s + "Hand", s + "ForeArm"});
    if (fingers) {
      n.push_back({s + "HandIndex1", s + "Hand"});
      n.push_back({s + "HandIndex2", s + "HandIndex1"});
      n.push_back({s + "HandIndex3", s + "HandIndex2"});
    }
  }
  for (const char* side : {"Left", "Right"}) {
    const std::string s = p + side;
    n.push_back({s + "UpLeg", p + "Hips"});
    n.push_back({s + "Leg", s + "UpLeg"});
    n.push_back({s + "Foot", s + "Leg"});
    n.push_back({s + toe, s + "Foot"});
  }
  return n;
}

void expect_body_mapped(const BvhMotion& bvh, const JointMap& map) {
  auto name = [&](int j) {
    return map.source[j] < 0 ? std::string("-") : bvh.joints()[map.source[j]].name;
  };
  EXPECT_NE(name(kPelvis).find("Hips"), std::string::npos);
  EXPECT_NE(name(kLeftHip).find("LeftUpLeg"), std::string::npos);
  EXPECT_NE(name(kLeftKnee).find("LeftLeg"), std::string::npos);
  EXPECT_NE(name(kLeftAnkle).find("LeftFoot"), std::string::npos);
  EXPECT_NE(name(kLeftFoot).find("LeftToe"), std::string::npos);
  EXPECT_NE(name(kLeftCollar).find("LeftShoulder"), std::string::npos);
  EXPECT_NE(name(kLeftShoulder).find("LeftArm"), std::string::npos);
  EXPECT_NE(name(kRightElbow).find("RightForeArm"), std::string::npos);
  EXPECT_NE(name(kRightWrist).find("RightHand"), std::string::npos);
  EXPECT_NE(name(kHead).find("Head"), std::string::npos);
}

TEST(JointMapTest, RecognisesCmuNaming) {
  const BvhMotion bvh = parse(skeleton(cmu_names("", false, "ToeBase")));
  const auto map = guess_joint_map(bvh, "cmu.bvh");
  ASSERT_TRUE(map.ok()) << map.status().to_string();
  EXPECT_EQ(map->naming, "cmu");
  EXPECT_EQ(map->spine.size(), 2u);
  expect_body_mapped(bvh, *map);
}

TEST(JointMapTest, AClavicleOfItsOwnMakesTheShoulderTheUpperArm) {
  // Rigs with a Collar or Clavicle joint (MotionBuilder, Vicon) call the upper arm "Shoulder";
  // in the CMU and Mixamo namings "Shoulder" is the collar itself.
  for (const std::string collar : {"Collar", "Clavicle"}) {
    std::vector<std::pair<std::string, std::string>> names = {
        {"Hips", ""}, {"Ab", "Hips"}, {"Chest", "Ab"}, {"Neck", "Chest"}, {"Head", "Neck"}};
    for (const std::string side : {"Left", "Right"}) {
      names.push_back({side + collar, "Chest"});
      names.push_back({side + "Shoulder", side + collar});
      names.push_back({side + "Elbow", side + "Shoulder"});
      names.push_back({side + "Wrist", side + "Elbow"});
    }
    for (const std::string side : {"Left", "Right"}) {
      names.push_back({side + "Hip", "Hips"});
      names.push_back({side + "Knee", side + "Hip"});
      names.push_back({side + "Ankle", side + "Knee"});
      names.push_back({side + "Toes", side + "Ankle"});
    }
    const BvhMotion bvh = parse(skeleton(names));
    const auto map = guess_joint_map(bvh, "mb.bvh");
    ASSERT_TRUE(map.ok()) << map.status().to_string();
    EXPECT_EQ(map->naming, "motionbuilder");
    EXPECT_EQ(bvh.joints()[map->source[kLeftCollar]].name, "Left" + collar);
    EXPECT_EQ(bvh.joints()[map->source[kRightShoulder]].name, "RightShoulder");
    EXPECT_EQ(bvh.joints()[map->source[kLeftElbow]].name, "LeftElbow");
  }
}

TEST(JointMapTest, RecognisesMixamoNamingWithFingers) {
  const BvhMotion bvh = parse(skeleton(cmu_names("mixamorig:", true, "ToeBase", true)));
  const auto map = guess_joint_map(bvh, "mixamo.bvh");
  ASSERT_TRUE(map.ok()) << map.status().to_string();
  EXPECT_EQ(map->naming, "mixamo");
  EXPECT_EQ(map->spine.size(), 3u);
  expect_body_mapped(bvh, *map);
  ASSERT_GE(map->source[kLeftIndex3], 0);
  EXPECT_EQ(bvh.joints()[map->source[kLeftIndex3]].name, "mixamorig:LeftHandIndex3");
  EXPECT_EQ(bvh.joints()[map->source[kRightIndex1]].name, "mixamorig:RightHandIndex1");
}

TEST(JointMapTest, RecognisesLafanNaming) {
  const BvhMotion bvh = parse(skeleton(cmu_names("", true, "Toe")));
  const auto map = guess_joint_map(bvh, "lafan.bvh");
  ASSERT_TRUE(map.ok()) << map.status().to_string();
  EXPECT_EQ(map->naming, "lafan1");
  expect_body_mapped(bvh, *map);
}

TEST(JointMapTest, UnknownSkeletonListsTheMissingSmplxJoints) {
  const BvhMotion bvh = parse(skeleton({{"Root", ""}, {"Thing", "Root"}, {"Other", "Thing"}}));
  const auto map = guess_joint_map(bvh, "odd.bvh");
  ASSERT_FALSE(map.ok());
  const std::string m = map.status().message();
  EXPECT_NE(m.find("odd.bvh"), std::string::npos) << m;
  EXPECT_NE(m.find("left_hip"), std::string::npos) << m;
  EXPECT_NE(m.find("right_wrist"), std::string::npos) << m;
  EXPECT_NE(m.find("neck"), std::string::npos) << m;
  // The pelvis was found ("Root"): it is not listed.
  EXPECT_EQ(m.find("pelvis"), std::string::npos) << m;
}

// Blender-style names the guess does not know, completed by a JSON map.
std::vector<std::pair<std::string, std::string>> blender_names() {
  return {{"Hips", ""},        {"Spine", "Hips"},     {"Chest", "Spine"},    {"Neck", "Chest"},
          {"Head", "Neck"},    {"Clav.L", "Chest"},   {"Up.L", "Clav.L"},    {"Low.L", "Up.L"},
          {"Paw.L", "Low.L"},  {"Clav.R", "Chest"},   {"Up.R", "Clav.R"},    {"Low.R", "Up.R"},
          {"Paw.R", "Low.R"},  {"Thigh.L", "Hips"},   {"Shin.L", "Thigh.L"}, {"Sole.L", "Shin.L"},
          {"Thigh.R", "Hips"}, {"Shin.R", "Thigh.R"}, {"Sole.R", "Shin.R"}};
}

std::string write(const testing::ScopedTempDir& dir, const std::string& text) {
  const std::string path = dir.file("map.json");
  std::ofstream(path) << text;
  return path;
}

TEST(JointMapTest, JsonMapCompletesAnUnknownSkeleton) {
  testing::ScopedTempDir dir;
  const BvhMotion bvh = parse(skeleton(blender_names()));
  ASSERT_FALSE(guess_joint_map(bvh, "b.bvh").ok());
  const std::string path = write(dir, R"({"units_m": 0.01, "joints": {
      "left_collar": "Clav.L", "left_shoulder": "Up.L", "left_elbow": "Low.L", "left_wrist": "Paw.L",
      "right_collar": "Clav.R", "right_shoulder": "Up.R", "right_elbow": "Low.R", "right_wrist": "Paw.R",
      "left_hip": "Thigh.L", "left_knee": "Shin.L", "left_ankle": "Sole.L",
      "right_hip": "Thigh.R", "right_knee": "Shin.R", "right_ankle": "Sole.R"}})");
  const auto map = load_joint_map(path, bvh, "b.bvh");
  ASSERT_TRUE(map.ok()) << map.status().to_string();
  EXPECT_DOUBLE_EQ(map->units_m, 0.01);
  EXPECT_EQ(bvh.joints()[map->source[kLeftWrist]].name, "Paw.L");
  EXPECT_EQ(bvh.joints()[map->source[kRightAnkle]].name, "Sole.R");
  EXPECT_EQ(map->spine.size(), 2u);
}

TEST(JointMapTest, JsonMapCanUnmapAJoint) {
  testing::ScopedTempDir dir;
  const BvhMotion bvh = parse(skeleton(cmu_names("", false, "ToeBase")));
  const auto map = load_joint_map(write(dir, R"({"joints": {"left_foot": null}})"), bvh, "c.bvh");
  ASSERT_TRUE(map.ok()) << map.status().to_string();
  EXPECT_EQ(map->source[kLeftFoot], -1);
  EXPECT_GE(map->source[kRightFoot], 0);
}

TEST(JointMapTest, JsonMapErrorsNameTheFileAndTheKey) {
  testing::ScopedTempDir dir;
  const BvhMotion bvh = parse(skeleton(cmu_names("", false, "ToeBase")));
  struct Case {
    const char* json;
    const char* expected;
  };
  const Case cases[] = {
      {R"({"joints": {"left_hip": "Nope"}})", "joints.left_hip: no joint 'Nope'"},
      {R"({"joints": {"left_tail": "Hips"}})", "joints.left_tail: not a SMPL-X joint name"},
      {R"({"joints": {"left_hip": 3}})", "joints.left_hip: expected a joint name or null"},
      {R"({"unit": 1})", "unknown key 'unit'"},
      {R"({"joints": {"spine2": "Spine"}})", "joints.spine2: the spine is every joint"},
      {R"({"units_m": -1})", "'units_m' must be a positive number"},
      {R"({"joints": [)", "parse error"},
  };
  for (const Case& c : cases) {
    const std::string path = write(dir, c.json);
    const auto map = load_joint_map(path, bvh, "c.bvh");
    ASSERT_FALSE(map.ok()) << c.json;
    EXPECT_NE(map.status().message().find(path), std::string::npos) << map.status().message();
    EXPECT_NE(map.status().message().find(c.expected), std::string::npos) << map.status().message();
  }
  const auto missing = load_joint_map(dir.file("absent.json"), bvh, "c.bvh");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("cannot open"), std::string::npos);
}

TEST(JointMapTest, NormalisedNames) {
  EXPECT_EQ(normalized_joint_name("mixamorig:Left_Fore-Arm"), "leftforearm");
  EXPECT_EQ(normalized_joint_name("Armature|Thigh.L"), "thighl");
}

}  // namespace
}  // namespace fusion::data
