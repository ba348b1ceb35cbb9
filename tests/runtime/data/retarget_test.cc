#include "data/retarget.h"

#include <gtest/gtest.h>

#include <random>
#include <sstream>

#include "body/kinematics.h"
#include "core/rotation.h"
#include "data/bvh_export.h"
#include "support/bvh_text.h"
#include "support/data_paths.h"

namespace fusion::data {
namespace {

using namespace body;
using Eigen::Matrix3f;
using Eigen::Vector3f;
using testing::TestJoint;

std::shared_ptr<const BodyModel> model() { return BodyModel::default_body(); }

Result<Retargeter> body_retarget(const BvhMotion& bvh, const RetargetParams& params = {}) {
  FUSION_ASSIGN_OR_RETURN(const JointMap map, guess_joint_map(bvh, "test.bvh"));
  return Retargeter::body(bvh, map, model(), params, "test.bvh");
}

// Random body and finger rotations (up to about 0.6 rad) and a wandering root.
Sequence random_sequence(int frames, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> n(0.0f, 0.3f);
  Sequence s;
  s.name = "random";
  s.fps = 30;
  for (int f = 0; f < frames; ++f) {
    Pose p = Pose::rest();
    p.translation = Vector3f(n(rng), 0.9f + 0.1f * n(rng), n(rng));
    for (int j = 0; j < kNumJoints; ++j) p.axis_angle[j] = Vector3f(n(rng), n(rng), n(rng));
    s.frames.push_back(p);
  }
  return s;
}

void expect_same_pose(const Pose& a, const Pose& b, float tolerance) {
  EXPECT_LT((a.translation - b.translation).norm(), tolerance);
  for (int j = 0; j < kNumJoints; ++j) {
    const Matrix3f ra = axis_angle_to_matrix<float>(a.axis_angle[j]);
    const Matrix3f rb = axis_angle_to_matrix<float>(b.axis_angle[j]);
    EXPECT_LT((ra - rb).norm(), tolerance) << keypoint_names()[j];
  }
}

TEST(RetargetTest, SmplxBvhRoundTripsExactly) {
  const Sequence in = random_sequence(5, 7);
  const auto bvh = BvhMotion::parse(smplx_bvh_text(in, *model()), "smplx.bvh");
  ASSERT_TRUE(bvh.ok()) << bvh.status().to_string();
  const auto map = guess_joint_map(*bvh, "smplx.bvh");
  ASSERT_TRUE(map.ok()) << map.status().to_string();
  EXPECT_EQ(map->naming, "smplx");
  EXPECT_EQ(map->spine.size(), 3u);
  const auto r = Retargeter::body(*bvh, *map, model(), {}, "smplx.bvh");
  ASSERT_TRUE(r.ok()) << r.status().to_string();
  EXPECT_DOUBLE_EQ(r->units_m(), 1.0);
  for (int f = 0; f < in.num_frames(); ++f) expect_same_pose(r->pose(f), in.frames[f], 2e-4f);
  EXPECT_LT(r->fidelity().mean_m, 1e-4);
}

// A CMU-named skeleton in T-pose built on the default body's rest offsets, in centimetres, with
// the capture's two-joint spine.
std::vector<TestJoint> cmu_tpose() {
  const auto& rest = model()->rest_positions();
  std::vector<TestJoint> joints;
  auto add = [&](const std::string& name, const std::string& parent, int k, int parent_k) {
    int p = -1;
    for (size_t i = 0; i < joints.size(); ++i)
      if (joints[i].name == parent) p = static_cast<int>(i);
    const Vector3f o = (parent_k < 0 ? rest[k] : Vector3f(rest[k] - rest[parent_k])) * 100.0f;
    joints.push_back({name, p, {o.x(), o.y(), o.z()}});
  };
  add("Hips", "", kPelvis, -1);
  add("Spine", "Hips", kSpine2, kPelvis);
  add("Spine1", "Spine", kSpine3, kSpine2);
  add("Neck", "Spine1", kNeck, kSpine3);
  add("Head", "Neck", kHead, kNeck);
  for (const bool left : {true, false}) {
    const std::string s = left ? "Left" : "Right";
    const int o = left ? 0 : 1;
    add(s + "Shoulder", "Spine1", kLeftCollar + o, kSpine3);
    add(s + "Arm", s + "Shoulder", kLeftShoulder + o, kLeftCollar + o);
    add(s + "ForeArm", s + "Arm", kLeftElbow + o, kLeftShoulder + o);
    add(s + "Hand", s + "ForeArm", kLeftWrist + o, kLeftElbow + o);
  }
  for (const bool left : {true, false}) {
    const std::string s = left ? "Left" : "Right";
    const int o = left ? 0 : 1;
    add(s + "UpLeg", "Hips", kLeftHip + o, kPelvis);
    add(s + "Leg", s + "UpLeg", kLeftKnee + o, kLeftHip + o);
    add(s + "Foot", s + "Leg", kLeftAnkle + o, kLeftKnee + o);
    add(s + "ToeBase", s + "Foot", kLeftFoot + o, kLeftAnkle + o);
  }
  return joints;
}

int index_of(const std::vector<TestJoint>& joints, const std::string& name) {
  for (size_t i = 0; i < joints.size(); ++i)
    if (joints[i].name == name) return static_cast<int>(i);
  return -1;
}

TEST(RetargetTest, TPosedCmuSkeletonKeepsItsLocalRotations) {
  const auto joints = cmu_tpose();
  std::vector<double> still(3 + 3 * joints.size(), 0.0), bent = still;
  bent[0] = 50, bent[1] = 95, bent[2] = -20;  // root position, cm
  // LeftLeg: 40 degrees about X (channels Z X Y); RightForeArm: 30 degrees about Y.
  bent[3 + 3 * index_of(joints, "LeftLeg") + 1] = 40;
  bent[3 + 3 * index_of(joints, "RightForeArm") + 2] = 30;
  const auto bvh = BvhMotion::parse(testing::bvh_text(joints, {still, bent}), "cmu.bvh");
  ASSERT_TRUE(bvh.ok()) << bvh.status().to_string();
  const auto r = body_retarget(*bvh);
  ASSERT_TRUE(r.ok()) << r.status().to_string();
  EXPECT_DOUBLE_EQ(r->units_m(), 0.01);
  const Pose p = r->pose(1);
  EXPECT_LT((p.translation - Vector3f(0.5f, 0.95f, -0.2f)).norm(), 1e-5f);
  EXPECT_LT((p.axis_angle[kLeftKnee] - Vector3f(40 * M_PI / 180, 0, 0)).norm(), 1e-5f);
  EXPECT_LT((p.axis_angle[kRightElbow] - Vector3f(0, 30 * M_PI / 180, 0)).norm(), 1e-5f);
  EXPECT_LT(p.axis_angle[kLeftHip].norm(), 1e-5f);
  EXPECT_LT(r->fidelity().mean_m, 1e-5);
}

TEST(RetargetTest, UnitsAreGuessedFromTheLegs) {
  auto joints = cmu_tpose();
  for (auto& j : joints)
    for (double& v : j.offset) v /= 100;  // metres
  std::vector<double> frame(3 + 3 * joints.size(), 0.0);
  frame[1] = 0.95;
  const auto bvh = BvhMotion::parse(testing::bvh_text(joints, {frame}), "m.bvh");
  ASSERT_TRUE(bvh.ok());
  const auto r = body_retarget(*bvh);
  ASSERT_TRUE(r.ok()) << r.status().to_string();
  EXPECT_DOUBLE_EQ(r->units_m(), 1.0);
  EXPECT_NEAR(r->pose(0).translation.y(), 0.95f, 1e-6f);
}

TEST(RetargetTest, StraightLineRestPoseIsAlignedThroughWorldSpace) {
  // The Bandai-Namco trap: every bone along its joint's local X, the zero pose a straight line,
  // the rest posture carried by large angles. Built here from a T-pose by giving each joint a
  // frame whose X runs along its bone and compensating in the parent's angles.
  const auto tpose = cmu_tpose();
  std::vector<TestJoint> line = tpose;
  std::vector<Eigen::Matrix3d> frame(tpose.size());  // world frame of each joint in the T-pose
  for (size_t i = 0; i < tpose.size(); ++i) {
    int child = -1;
    for (size_t k = 0; k < tpose.size(); ++k)
      if (tpose[k].parent == static_cast<int>(i) && child < 0) child = static_cast<int>(k);
    const Eigen::Vector3d bone = child >= 0 ? Eigen::Vector3d(tpose[child].offset.data())
                                            : Eigen::Vector3d(tpose[i].offset.data());
    frame[i] =
        Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitX(), bone).toRotationMatrix();
  }
  std::vector<double> row(3 + 3 * tpose.size(), 0.0);
  row[1] = 95;
  for (size_t i = 0; i < tpose.size(); ++i) {
    const int p = tpose[i].parent;
    const Eigen::Matrix3d parent = p < 0 ? Eigen::Matrix3d::Identity() : frame[p];
    const Eigen::Vector3d offset = parent.transpose() * Eigen::Vector3d(tpose[i].offset.data());
    if (p >= 0) line[i].offset = {offset.x(), offset.y(), offset.z()};
    const Eigen::Matrix3d local = parent.transpose() * frame[i];
    const Eigen::Vector3d zxy = local.eulerAngles(2, 0, 1) * 180 / M_PI;
    for (int k = 0; k < 3; ++k) row[3 + 3 * i + k] = zxy[k];
  }
  const auto bvh = BvhMotion::parse(testing::bvh_text(line, {row}), "line.bvh");
  ASSERT_TRUE(bvh.ok()) << bvh.status().to_string();
  const auto r = body_retarget(*bvh);
  ASSERT_TRUE(r.ok()) << r.status().to_string();
  // The source stands in the T-pose: every joint's position is reproduced, whatever the angles.
  EXPECT_LT(r->fidelity().mean_m, 1e-4);
  FkFrame fk;
  forward_kinematics(*model(), r->pose(0), &fk);
  EXPECT_LT(
      (fk.positions[kLeftWrist] - model()->rest_positions()[kLeftWrist] - Vector3f(0, 0.95f, 0))
          .norm(),
      1e-3f);
}

TEST(RetargetTest, RealBandaiTakeWithinOneCentimetre) {
  FUSION_REQUIRE_CAPTURES();
  const auto path =
      (testing::data_dir() / "bandai2" / "data" / "dataset-2_walk_normal_001.bvh").string();
  const auto bvh = BvhMotion::read(path);
  ASSERT_TRUE(bvh.ok()) << bvh.status().to_string();
  const auto map = guess_joint_map(*bvh, path);
  ASSERT_TRUE(map.ok()) << map.status().to_string();
  EXPECT_EQ(map->naming, "bandai-namco");
  EXPECT_EQ(map->spine.size(), 2u);
  const auto r = Retargeter::body(*bvh, *map, model(), {}, path);
  ASSERT_TRUE(r.ok()) << r.status().to_string();
  EXPECT_DOUBLE_EQ(r->units_m(), 0.01);
  const RetargetFidelity f = r->fidelity();
  ASSERT_EQ(f.groups.size(), 3u);  // legs, spine and head, arms: no fingers in this capture
  for (const auto& g : f.groups) EXPECT_LT(g.mean_m, 0.01) << g.name;
  const Sequence s = r->sequence("walk", path);
  EXPECT_EQ(s.num_frames(), bvh->num_frames());  // 30 fps already
  EXPECT_FALSE(s.has_hands);
}

TEST(RetargetTest, RealManipNetHandIsReflectedAndWithinOneCentimetre) {
  FUSION_REQUIRE_CAPTURES();
  for (const char* file : {"leftHand.bvh", "rightHand.bvh"}) {
    const auto path = (testing::data_dir() / "manipnet" / "cup1" / file).string();
    const auto bvh = BvhMotion::read(path);
    ASSERT_TRUE(bvh.ok()) << bvh.status().to_string();
    const Side side = file[0] == 'l' ? Side::kLeft : Side::kRight;
    const auto r = Retargeter::hand(*bvh, side, model(), {}, path);
    ASSERT_TRUE(r.ok()) << r.status().to_string();
    EXPECT_TRUE(r->reflected()) << "ManipNet files are left-handed (Unity)";
    EXPECT_DOUBLE_EQ(r->units_m(), 0.1);
    const RetargetFidelity f = r->fidelity();
    EXPECT_LT(f.mean_m, 0.01);
    const HandClip clip = r->hand_clip("cup1", path);
    EXPECT_EQ(clip.side, side);
    EXPECT_EQ(clip.num_frames(), (bvh->num_frames() - 1) / 4 + 1);  // 120 -> 30 fps
  }
}

TEST(RetargetTest, HandSkeletonMissingJointsIsReported) {
  const std::vector<TestJoint> joints = {{"WRIST", -1, {0, 0, 0}}, {"INDEX_MCP", 0, {1, 0, 0}}};
  const auto bvh =
      BvhMotion::parse(testing::bvh_text(joints, {{0, 0, 0, 0, 0, 0, 0, 0, 0}}), "h.bvh");
  ASSERT_TRUE(bvh.ok());
  const auto r = Retargeter::hand(*bvh, Side::kRight, model(), {}, "h.bvh");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("h.bvh: not a ManipNet-style hand skeleton"),
            std::string::npos);
  EXPECT_NE(r.status().message().find("THUMB_CMC_AA"), std::string::npos);
}

// A skeleton placed on the default body's rest joints: (name, parent, where it stands, in metres)
// scaled to file units (metres per unit `units_m`), optionally Z-up.
struct Placed {
  std::string name, parent;
  Vector3f where;
};
std::vector<TestJoint> placed_skeleton(const std::vector<Placed>& list, double units_m,
                                       bool z_up = false) {
  std::vector<TestJoint> joints;
  auto file = [&](const Vector3f& v) {  // body (Y up) -> file axes (Z up: x, -z, y)
    const Eigen::Vector3d d = v.cast<double>() / units_m;
    return z_up ? std::array<double, 3>{d.x(), -d.z(), d.y()}
                : std::array<double, 3>{d.x(), d.y(), d.z()};
  };
  for (const Placed& j : list) {
    int p = -1;
    Vector3f origin = Vector3f::Zero();
    for (size_t i = 0; i < list.size() && i < joints.size(); ++i)
      if (list[i].name == j.parent) p = static_cast<int>(i), origin = list[i].where;
    joints.push_back({j.name, p, file(j.where - origin)});
  }
  return joints;
}

// The CMU release's layout (subject 01 of the community BVH conversion): Hips carries LHipJoint,
// RHipJoint and LowerBack at zero offset; LowerBack, Spine, Spine1, Neck, Neck1, Head; arms
// through LeftShoulder (the collar), LeftArm, LeftForeArm, LeftHand, then LeftFingerBase,
// LeftHandIndex1 and LThumb.
std::vector<Placed> cmu_release_layout() {
  const auto& r = model()->rest_positions();
  std::vector<Placed> l = {
      {"Hips", "", r[kPelvis]},           {"LowerBack", "Hips", r[kPelvis]},
      {"Spine", "LowerBack", r[kSpine2]}, {"Spine1", "Spine", r[kSpine3]},
      {"Neck", "Spine1", r[kNeck]},       {"Neck1", "Neck", 0.5f * (r[kNeck] + r[kHead])},
      {"Head", "Neck1", r[kHead]}};
  for (const bool left : {true, false}) {
    const std::string s = left ? "Left" : "Right";
    const int o = left ? 0 : 1;
    const Vector3f wrist = r[kLeftWrist + o];
    const int index1 = left ? kLeftIndex1 : kRightIndex1,
              thumb1 = left ? kLeftThumb1 : kRightThumb1;
    l.push_back({s + "Shoulder", "Spine1", r[kLeftCollar + o]});
    l.push_back({s + "Arm", s + "Shoulder", r[kLeftShoulder + o]});
    l.push_back({s + "ForeArm", s + "Arm", r[kLeftElbow + o]});
    l.push_back({s + "Hand", s + "ForeArm", wrist});
    l.push_back({s + "FingerBase", s + "Hand", 0.5f * (wrist + r[index1])});
    l.push_back({s + "HandIndex1", s + "FingerBase", r[index1]});
    l.push_back({std::string(left ? "L" : "R") + "Thumb", s + "Hand", r[thumb1]});
  }
  for (const bool left : {true, false}) {
    const std::string s = left ? "Left" : "Right";
    const int o = left ? 0 : 1;
    l.push_back({std::string(left ? "L" : "R") + "HipJoint", "Hips", r[kPelvis]});
    l.push_back({s + "UpLeg", std::string(left ? "L" : "R") + "HipJoint", r[kLeftHip + o]});
    l.push_back({s + "Leg", s + "UpLeg", r[kLeftKnee + o]});
    l.push_back({s + "Foot", s + "Leg", r[kLeftAnkle + o]});
    l.push_back({s + "ToeBase", s + "Foot", r[kLeftFoot + o]});
  }
  return l;
}

// The MotionBuilder / Vicon family: 21 joints, Ab and Chest for the spine, Collar then Shoulder
// (the upper arm), no fingers.
std::vector<Placed> motionbuilder_layout() {
  const auto& r = model()->rest_positions();
  std::vector<Placed> l = {{"Hips", "", r[kPelvis]},
                           {"Ab", "Hips", r[kSpine2]},
                           {"Chest", "Ab", r[kSpine3]},
                           {"Neck", "Chest", r[kNeck]},
                           {"Head", "Neck", r[kHead]}};
  // Each side's chain from `top` down: names after "Left"/"Right", on the left joints (the right
  // ones follow them in SMPL-X's order).
  auto limb = [&](const std::string& top, const std::array<const char*, 4>& names,
                  const std::array<int, 4>& left_joints) {
    for (const bool left : {true, false}) {
      const std::string side = left ? "Left" : "Right";
      std::string parent = top;
      for (size_t k = 0; k < names.size(); ++k) {
        l.push_back({side + names[k], parent, r[left_joints[k] + (left ? 0 : 1)]});
        parent = side + names[k];
      }
    }
  };
  limb("Chest", {"Collar", "Shoulder", "Elbow", "Wrist"},
       {kLeftCollar, kLeftShoulder, kLeftElbow, kLeftWrist});
  limb("Hips", {"Hip", "Knee", "Ankle", "Toes"}, {kLeftHip, kLeftKnee, kLeftAnkle, kLeftFoot});
  return l;
}

// `seconds` of motion at `fps`: the root walking forward (+Z body, file axes), knees and
// elbows bending (Z X Y channels: X second).
std::vector<std::vector<double>> walking_rows(const std::vector<TestJoint>& joints, double fps,
                                              double seconds, double units_m, bool z_up) {
  std::vector<std::vector<double>> rows;
  const int n = static_cast<int>(std::lround(fps * seconds));
  const Vector3f pelvis = model()->rest_positions()[kPelvis];
  for (int f = 0; f < n; ++f) {
    const double t = f / fps;
    std::vector<double> row(3 + 3 * joints.size(), 0.0);
    const Eigen::Vector3d root(pelvis.x(), pelvis.y(), pelvis.z() + 1.2 * t);
    const Eigen::Vector3d r = root / units_m;
    row[0] = r.x(), row[1] = z_up ? -r.z() : r.y(), row[2] = z_up ? r.y() : r.z();
    for (size_t i = 0; i < joints.size(); ++i) {
      const std::string& name = joints[i].name;
      const double bend = 20 + 20 * std::sin(2 * M_PI * t);
      if (name == "LeftLeg" || name == "LeftKnee") row[3 + 3 * i + 1] = bend;
      if (name == "RightForeArm" || name == "RightElbow") row[3 + 3 * i + 0] = bend;
    }
    rows.push_back(row);
  }
  return rows;
}

TEST(RetargetLayoutTest, CmuReleaseWithZeroLengthBonesAt120Hz) {
  // Was: "joint 'Hips' has no bone to align" (every child of Hips at zero offset).
  const double units = 0.0254 / 0.45;
  const auto joints = placed_skeleton(cmu_release_layout(), units);
  const auto bvh = BvhMotion::parse(
      testing::bvh_text(joints, walking_rows(joints, 120, 2, units, false), 1.0 / 120),
      "01_01.bvh");
  ASSERT_TRUE(bvh.ok()) << bvh.status().to_string();
  const auto map = guess_joint_map(*bvh, "01_01.bvh");
  ASSERT_TRUE(map.ok()) << map.status().to_string();
  EXPECT_EQ(map->naming, "cmu");
  EXPECT_EQ(map->spine.size(), 3u);  // LowerBack, Spine, Spine1
  const auto r = Retargeter::body(*bvh, *map, model(), {}, "01_01.bvh");
  ASSERT_TRUE(r.ok()) << r.status().to_string();
  // The unit from the skeleton's height: about 1/0.45 inch, no common unit (within the 2% by
  // which a two-bone trunk differs from the body's three).
  EXPECT_NEAR(r->units_m(), units, 0.02 * units);
  // Legs and arms within a centimetre; the trunk within two (LowerBack stands at the hips,
  // where SMPL-X's spine1 does not, so the two joints it is compared with are apart at rest).
  const RetargetFidelity f = r->fidelity();
  for (const auto& g : f.groups)
    EXPECT_LT(g.mean_m, g.name == "spine and head" ? 0.02 : 0.01) << g.name;
  const Sequence s = r->sequence("01_01", "01_01.bvh");
  EXPECT_DOUBLE_EQ(s.fps, 30);
  EXPECT_EQ(s.num_frames(), 60);  // 240 rows at 120 Hz
  // The root walks 1.2 m/s in metres, not in file units.
  EXPECT_NEAR(s.frames.back().translation.z() - s.frames.front().translation.z(), 1.2 * 59 / 30,
              0.05);
}

TEST(RetargetLayoutTest, MotionBuilderTakeWithAnExtraRowAt100Hz) {
  // Was: "data after the last of 3069 frames". Centimetres, 100 Hz, one row more than Frames:.
  const auto joints = placed_skeleton(motionbuilder_layout(), 0.01);
  auto rows = walking_rows(joints, 100, 3, 0.01, false);
  std::string text = testing::bvh_text(joints, rows, 0.01);
  std::vector<double> extra = rows.back();
  std::ostringstream line;
  for (size_t k = 0; k < extra.size(); ++k) line << (k ? " " : "") << extra[k];
  text += line.str() + "\n";
  const auto bvh = BvhMotion::parse(text, "take.bvh");
  ASSERT_TRUE(bvh.ok()) << bvh.status().to_string();
  EXPECT_EQ(bvh->num_frames(), 301);
  ASSERT_EQ(bvh->warnings().size(), 1u);
  EXPECT_NE(bvh->warnings()[0].find("Frames: says 300 but the motion section has 301 rows"),
            std::string::npos);
  const auto map = guess_joint_map(*bvh, "take.bvh");
  ASSERT_TRUE(map.ok()) << map.status().to_string();
  EXPECT_EQ(map->naming, "motionbuilder");
  auto name = [&](int j) { return bvh->joints()[map->source[j]].name; };
  EXPECT_EQ(name(kLeftCollar), "LeftCollar");
  EXPECT_EQ(name(kLeftShoulder), "LeftShoulder");
  EXPECT_EQ(name(kRightElbow), "RightElbow");
  EXPECT_EQ(name(kLeftHip), "LeftHip");
  EXPECT_EQ(name(kLeftFoot), "LeftToes");
  EXPECT_EQ(map->spine.size(), 2u);  // Ab, Chest
  const auto r = Retargeter::body(*bvh, *map, model(), {}, "take.bvh");
  ASSERT_TRUE(r.ok()) << r.status().to_string();
  EXPECT_DOUBLE_EQ(r->units_m(), 0.01);
  for (const auto& g : r->fidelity().groups) EXPECT_LT(g.mean_m, 0.01) << g.name;
  const Sequence s = r->sequence("take", "take.bvh");
  EXPECT_EQ(s.num_frames(), 91);  // 3 s at 30 fps, both ends
  EXPECT_FALSE(s.has_hands);
  // No fingers in the file: the body's rest fingers.
  for (int j = kLeftIndex1; j < kNumJoints; ++j)
    EXPECT_LT(s.frames[10].axis_angle[j].norm(), 1e-6f) << keypoint_names()[j];
}

TEST(RetargetLayoutTest, ZUpFilesAreDetectedOrSelected) {
  const auto joints = placed_skeleton(motionbuilder_layout(), 0.01, /*z_up=*/true);
  const auto bvh = BvhMotion::parse(
      testing::bvh_text(joints, walking_rows(joints, 30, 1, 0.01, true)), "zup.bvh");
  ASSERT_TRUE(bvh.ok()) << bvh.status().to_string();
  const auto map = guess_joint_map(*bvh, "zup.bvh");
  ASSERT_TRUE(map.ok()) << map.status().to_string();
  for (const UpAxis up : {UpAxis::kDetect, UpAxis::kZ}) {
    RetargetParams params;
    params.up = up;
    const auto r = Retargeter::body(*bvh, *map, model(), params, "zup.bvh");
    ASSERT_TRUE(r.ok()) << r.status().to_string();
    EXPECT_LT(r->fidelity().mean_m, 0.01);
    // Standing up in the SMPL-X world: the head above the pelvis.
    FkFrame fk;
    forward_kinematics(*model(), r->pose(0), &fk);
    EXPECT_GT(fk.positions[kHead].y() - fk.positions[kPelvis].y(), 0.4f);
  }
  // Told it is Y-up, the body lies on its back: the head is not above the pelvis.
  RetargetParams y_up;
  y_up.up = UpAxis::kY;
  const auto r = Retargeter::body(*bvh, *map, model(), y_up, "zup.bvh");
  ASSERT_TRUE(r.ok()) << r.status().to_string();
  FkFrame fk;
  forward_kinematics(*model(), r->pose(0), &fk);
  EXPECT_LT(fk.positions[kHead].y() - fk.positions[kPelvis].y(), 0.2f);
  EXPECT_FALSE(parse_up_axis("x", "--up").ok());
  EXPECT_EQ(parse_up_axis("x", "--up").status().message(), "--up 'x': expected y, z or detect");
}

}  // namespace
}  // namespace fusion::data
