#include "data/retarget.h"

#include <gtest/gtest.h>

#include <random>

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

}  // namespace
}  // namespace fusion::data
