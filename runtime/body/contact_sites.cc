#include "body/contact_sites.h"

#include <string>

namespace fusion::body {
namespace {

using Eigen::Vector3f;
using Rest = std::array<Vector3f, kNumKeypoints>;

// Body-surface radii of an average adult, metres (anthropometric estimates, not SMPL-X data).
constexpr float kHeadRadius = 0.095f;
constexpr float kNeckRadius = 0.055f;
constexpr float kUpperArmRadius = 0.047f;
constexpr float kElbowRadius = 0.040f;
constexpr float kWristRadius = 0.028f;
constexpr float kPalmHalfThickness = 0.016f;
constexpr float kPalmHalfWidth = 0.040f;
constexpr float kFingerRadius = 0.009f;
constexpr float kThighRadius = 0.075f;
constexpr float kKneeRadius = 0.052f;
constexpr float kAnkleRadius = 0.035f;

// Unit directions in the rest pose: +X is the body's left, +Y up, +Z forward.
const Vector3f kUp = Vector3f::UnitY(), kDown = -Vector3f::UnitY();
const Vector3f kFront = Vector3f::UnitZ(), kBack = -Vector3f::UnitZ();

class SiteBuilder {
 public:
  explicit SiteBuilder(const Rest& rest) : rest_(rest) {}

  // A site at world point `p` (rest pose), carried by `joint`.
  void add(std::string name, int joint, const Vector3f& p) {
    sites_.push_back({std::move(name), joint, p - rest_[joint], -1});
  }
  // On the surface of the segment joint -> child, `frac` of the way, `radius` along `dir`.
  void on_segment(std::string name, int joint, int child, float frac, const Vector3f& dir,
                  float radius) {
    add(std::move(name), joint, lerp(joint, child, frac) + radius * dir.normalized());
  }
  Vector3f lerp(int a, int b, float t) const { return rest_[a] + t * (rest_[b] - rest_[a]); }
  const Vector3f& at(int j) const { return rest_[j]; }
  std::vector<ContactSite> take() { return std::move(sites_); }

 private:
  const Rest& rest_;
  std::vector<ContactSite> sites_;
};

struct Side {
  const char* name;  // "left" / "right"
  float out;         // +1 for left (+X), -1 for right
  int hip, knee, ankle, foot, collar, shoulder, elbow, wrist;
  int thumb1, index1, middle1, ring1, pinky1;
  int tips;  // first fingertip keypoint (thumb)
};

constexpr Side kSides[2] = {
    {"left", 1.f, kLeftHip, kLeftKnee, kLeftAnkle, kLeftFoot, kLeftCollar, kLeftShoulder,
     kLeftElbow, kLeftWrist, kLeftThumb1, kLeftIndex1, kLeftMiddle1, kLeftRing1, kLeftPinky1,
     kLeftThumbTip},
    {"right", -1.f, kRightHip, kRightKnee, kRightAnkle, kRightFoot, kRightCollar, kRightShoulder,
     kRightElbow, kRightWrist, kRightThumb1, kRightIndex1, kRightMiddle1, kRightRing1, kRightPinky1,
     kRightThumbTip},
};

void add_head(SiteBuilder& b) {
  const Vector3f center = b.at(kHead) + Vector3f(0, 0.075f, 0.015f);
  struct Dir {
    const char* name;
    Vector3f dir;
    float extra;
  };
  const Dir dirs[] = {
      {"top_of_head", {0, 1, 0}, 0},
      {"forehead", {0, 0.45f, 0.9f}, 0},
      {"back_of_head", {0, 0.2f, -1}, 0},
      {"nose", {0, 0, 1}, 0.02f},
      {"mouth", {0, -0.4f, 0.92f}, 0},
      {"chin", {0, -0.8f, 0.6f}, 0},
      {"left_cheek", {0.6f, -0.15f, 0.78f}, 0},
      {"right_cheek", {-0.6f, -0.15f, 0.78f}, 0},
      {"left_ear", {1, 0, 0}, 0},
      {"right_ear", {-1, 0, 0}, 0},
      {"left_eye", {0.35f, 0.2f, 0.92f}, 0},
      {"right_eye", {-0.35f, 0.2f, 0.92f}, 0},
      {"left_temple", {0.8f, 0.35f, 0.45f}, 0},
      {"right_temple", {-0.8f, 0.35f, 0.45f}, 0},
      {"left_jaw", {0.7f, -0.55f, 0.45f}, 0},
      {"right_jaw", {-0.7f, -0.55f, 0.45f}, 0},
  };
  for (const auto& d : dirs)
    b.add(d.name, kHead, center + (kHeadRadius + d.extra) * d.dir.normalized());
  b.on_segment("neck_front", kNeck, kHead, 0.5f, kFront, kNeckRadius);
  b.on_segment("neck_back", kNeck, kHead, 0.5f, kBack, kNeckRadius);
  b.on_segment("left_neck", kNeck, kHead, 0.5f, Vector3f::UnitX(), kNeckRadius);
  b.on_segment("right_neck", kNeck, kHead, 0.5f, -Vector3f::UnitX(), kNeckRadius);
  b.on_segment("throat", kNeck, kHead, 0.15f, kFront, kNeckRadius);
}

void add_torso(SiteBuilder& b) {
  // Elliptic cross-sections at each spine joint: (half width, half depth) in metres.
  struct Ring {
    int joint;
    float half_width, half_depth;
  };
  auto on_ring = [&](const std::string& name, const Ring& r, float x, float y, float z_sign) {
    // x in [-1, 1] across the width; the depth follows the ellipse.
    const float z = z_sign * r.half_depth * std::sqrt(std::max(0.f, 1.f - x * x));
    b.add(name, r.joint, b.at(r.joint) + Vector3f(x * r.half_width, y, z));
  };
  const Ring chest{kSpine3, 0.150f, 0.110f}, stomach{kSpine2, 0.140f, 0.105f},
      belly{kSpine1, 0.145f, 0.110f}, pelvis{kPelvis, 0.160f, 0.110f};
  on_ring("sternum", chest, 0, 0.02f, 1);
  on_ring("upper_chest", chest, 0, 0.10f, 1);
  on_ring("left_chest", chest, 0.5f, 0.03f, 1);
  on_ring("right_chest", chest, -0.5f, 0.03f, 1);
  on_ring("upper_back", chest, 0, 0.08f, -1);
  on_ring("left_shoulder_blade", chest, 0.5f, 0.06f, -1);
  on_ring("right_shoulder_blade", chest, -0.5f, 0.06f, -1);
  on_ring("left_ribs", chest, 0.98f, -0.04f, 1);
  on_ring("right_ribs", chest, -0.98f, -0.04f, 1);

  on_ring("upper_belly", stomach, 0, 0.0f, 1);
  on_ring("left_upper_belly", stomach, 0.55f, 0.0f, 1);
  on_ring("right_upper_belly", stomach, -0.55f, 0.0f, 1);
  on_ring("middle_back", stomach, 0, 0.0f, -1);
  on_ring("left_lower_ribs", stomach, 0.98f, 0.0f, 1);
  on_ring("right_lower_ribs", stomach, -0.98f, 0.0f, 1);

  on_ring("belly_button", belly, 0, 0.0f, 1);
  on_ring("left_belly", belly, 0.55f, 0.0f, 1);
  on_ring("right_belly", belly, -0.55f, 0.0f, 1);
  on_ring("lower_back", belly, 0, 0.0f, -1);
  on_ring("left_lower_back", belly, 0.5f, 0.0f, -1);
  on_ring("right_lower_back", belly, -0.5f, 0.0f, -1);
  on_ring("left_waist", belly, 0.98f, 0.0f, 1);
  on_ring("right_waist", belly, -0.98f, 0.0f, 1);

  on_ring("lower_belly", pelvis, 0, 0.02f, 1);
  on_ring("left_hip_bone", pelvis, 0.7f, 0.04f, 1);
  on_ring("right_hip_bone", pelvis, -0.7f, 0.04f, 1);
  on_ring("left_hip", pelvis, 0.99f, -0.03f, 1);
  on_ring("right_hip", pelvis, -0.99f, -0.03f, 1);
  on_ring("left_buttock", pelvis, 0.45f, -0.07f, -1);
  on_ring("right_buttock", pelvis, -0.45f, -0.07f, -1);
  on_ring("tailbone", pelvis, 0, 0.0f, -1);
  b.add("crotch", kPelvis, b.at(kPelvis) + Vector3f(0, -0.11f, 0.02f));
}

void add_arm(SiteBuilder& b, const Side& s) {
  const std::string n = s.name;
  b.add(n + "_shoulder", s.shoulder, b.at(s.shoulder) + Vector3f(0, 0.05f, 0));
  b.add(n + "_shoulder_front", s.shoulder, b.at(s.shoulder) + Vector3f(0, 0.01f, 0.05f));
  b.add(n + "_shoulder_back", s.shoulder, b.at(s.shoulder) + Vector3f(0, 0.01f, -0.05f));
  b.on_segment(n + "_collarbone", s.collar, s.shoulder, 0.5f, Vector3f(0, 0.6f, 0.8f), 0.03f);

  b.on_segment(n + "_deltoid", s.shoulder, s.elbow, 0.15f, kUp, kUpperArmRadius);
  b.on_segment(n + "_armpit", s.shoulder, s.elbow, 0.05f, kDown, kUpperArmRadius);
  b.on_segment(n + "_biceps", s.shoulder, s.elbow, 0.5f, kFront, kUpperArmRadius);
  b.on_segment(n + "_triceps", s.shoulder, s.elbow, 0.5f, kBack, kUpperArmRadius);
  b.on_segment(n + "_upper_arm_outside", s.shoulder, s.elbow, 0.5f, kUp, kUpperArmRadius);
  b.on_segment(n + "_upper_arm_inside", s.shoulder, s.elbow, 0.5f, kDown, kUpperArmRadius);
  b.on_segment(n + "_lower_biceps", s.shoulder, s.elbow, 0.8f, kFront, kUpperArmRadius);
  b.on_segment(n + "_lower_triceps", s.shoulder, s.elbow, 0.8f, kBack, kUpperArmRadius);

  b.on_segment(n + "_elbow", s.elbow, s.wrist, 0.0f, kBack, kElbowRadius);
  b.on_segment(n + "_elbow_inside", s.elbow, s.wrist, 0.0f, kFront, kElbowRadius);
  b.on_segment(n + "_elbow_outside", s.elbow, s.wrist, 0.0f, kUp, kElbowRadius);

  // Forearm, palm down at rest: top = back of the forearm (+Y), bottom = its inner side.
  for (const auto& [level, frac] : {std::pair{"upper", 0.3f}, std::pair{"lower", 0.7f}}) {
    const float r = kElbowRadius + frac * (kWristRadius - kElbowRadius);
    b.on_segment(n + "_forearm_top_" + level, s.elbow, s.wrist, frac, kUp, r);
    b.on_segment(n + "_forearm_bottom_" + level, s.elbow, s.wrist, frac, kDown, r);
    b.on_segment(n + "_forearm_thumb_side_" + level, s.elbow, s.wrist, frac, kFront, r);
    b.on_segment(n + "_forearm_pinky_side_" + level, s.elbow, s.wrist, frac, kBack, r);
  }
  b.on_segment(n + "_wrist_top", s.wrist, s.middle1, 0.0f, kUp, kWristRadius * 0.8f);
  b.on_segment(n + "_wrist_bottom", s.wrist, s.middle1, 0.0f, kDown, kWristRadius * 0.8f);
  b.on_segment(n + "_wrist_thumb_side", s.wrist, s.middle1, 0.0f, kFront, kWristRadius);
  b.on_segment(n + "_wrist_pinky_side", s.wrist, s.middle1, 0.0f, kBack, kWristRadius);
}

void add_hand(SiteBuilder& b, const Side& s) {
  const std::string n = s.name;
  // Palm centre half way from the wrist to the middle knuckle, palm facing down at rest.
  b.on_segment(n + "_palm", s.wrist, s.middle1, 0.5f, kDown, kPalmHalfThickness);
  b.on_segment(n + "_palm_upper", s.wrist, s.middle1, 0.85f, kDown, kPalmHalfThickness);
  b.on_segment(n + "_palm_heel", s.wrist, s.middle1, 0.2f, kDown, kPalmHalfThickness);
  b.add(n + "_palm_thumb_side", s.wrist,
        b.lerp(s.wrist, s.middle1, 0.5f) + Vector3f(0, -kPalmHalfThickness * 0.6f, kPalmHalfWidth));
  b.add(
      n + "_palm_pinky_side", s.wrist,
      b.lerp(s.wrist, s.middle1, 0.5f) + Vector3f(0, -kPalmHalfThickness * 0.6f, -kPalmHalfWidth));
  b.on_segment(n + "_back_of_hand", s.wrist, s.middle1, 0.5f, kUp, kPalmHalfThickness);
  b.on_segment(n + "_back_of_hand_upper", s.wrist, s.middle1, 0.85f, kUp, kPalmHalfThickness);
  b.on_segment(n + "_back_of_hand_lower", s.wrist, s.middle1, 0.2f, kUp, kPalmHalfThickness);

  struct Finger {
    const char* name;
    int base;
    int tip;
  };
  const Finger fingers[] = {{"thumb", s.thumb1, s.tips},
                            {"index", s.index1, s.tips + 1},
                            {"middle", s.middle1, s.tips + 2},
                            {"ring", s.ring1, s.tips + 3},
                            {"pinky", s.pinky1, s.tips + 4}};
  for (const auto& f : fingers) {
    const std::string fn = n + "_" + f.name;
    const int j1 = f.base, j2 = f.base + 1, j3 = f.base + 2;
    if (std::string(f.name) != "thumb") b.on_segment(fn + "_knuckle", j1, j2, 0.0f, kUp, 0.012f);
    b.add(fn + "_tip", f.tip, b.at(f.tip));
    const Vector3f along = (b.at(f.tip) - b.at(j3)).normalized();
    b.add(fn + "_pad", j3, b.at(f.tip) - 0.008f * along + kFingerRadius * kDown);
    b.add(fn + "_nail", j3, b.at(f.tip) - 0.008f * along + kFingerRadius * kUp);
    b.on_segment(fn + "_middle", j2, j3, 0.5f, kDown, kFingerRadius);
    b.on_segment(fn + "_base", j1, j2, 0.5f, kDown, kFingerRadius * 1.1f);
  }
}

void add_leg(SiteBuilder& b, const Side& s) {
  const std::string n = s.name;
  const Vector3f out = s.out * Vector3f::UnitX();
  for (const auto& [level, frac] : {std::pair{"upper", 0.3f}, std::pair{"lower", 0.7f}}) {
    const float r = kThighRadius + frac * (kKneeRadius - kThighRadius);
    b.on_segment(n + "_thigh_front_" + level, s.hip, s.knee, frac, kFront, r);
    b.on_segment(n + "_thigh_back_" + level, s.hip, s.knee, frac, kBack, r);
    b.on_segment(n + "_thigh_outside_" + level, s.hip, s.knee, frac, out, r);
    b.on_segment(n + "_thigh_inside_" + level, s.hip, s.knee, frac, -out, r);
  }
  b.on_segment(n + "_knee", s.knee, s.ankle, 0.0f, kFront, kKneeRadius);
  b.on_segment(n + "_back_of_knee", s.knee, s.ankle, 0.0f, kBack, kKneeRadius);
  b.on_segment(n + "_knee_outside", s.knee, s.ankle, 0.0f, out, kKneeRadius);
  b.on_segment(n + "_knee_inside", s.knee, s.ankle, 0.0f, -out, kKneeRadius);
  for (const auto& [level, frac] : {std::pair{"upper", 0.35f}, std::pair{"lower", 0.7f}}) {
    const float r = kKneeRadius + frac * (kAnkleRadius - kKneeRadius);
    b.on_segment(n + "_shin_" + level, s.knee, s.ankle, frac, kFront, r * 0.8f);
    b.on_segment(n + "_calf_" + level, s.knee, s.ankle, frac, kBack, r * 1.1f);
    b.on_segment(n + "_lower_leg_outside_" + level, s.knee, s.ankle, frac, out, r);
    b.on_segment(n + "_lower_leg_inside_" + level, s.knee, s.ankle, frac, -out, r);
  }
  b.on_segment(n + "_ankle_outside", s.ankle, s.foot, 0.0f, out, kAnkleRadius);
  b.on_segment(n + "_ankle_inside", s.ankle, s.foot, 0.0f, -out, kAnkleRadius);
  b.on_segment(n + "_achilles", s.ankle, s.foot, 0.0f, kBack, kAnkleRadius);
  b.add(n + "_heel", s.ankle, b.at(s.ankle) + Vector3f(0, -0.05f, -0.045f));
  b.on_segment(n + "_foot_top", s.ankle, s.foot, 0.5f, kUp, 0.03f);
  b.on_segment(n + "_sole", s.ankle, s.foot, 0.5f, kDown, 0.035f);
  b.on_segment(n + "_ball_of_foot", s.foot, s.foot, 0.0f, kDown, 0.02f);
  b.add(n + "_toes", s.foot, b.at(s.foot) + Vector3f(0, -0.005f, 0.045f));
}

}  // namespace

std::vector<Capsule> make_capsules() {
  std::vector<Capsule> caps = {
      {"head", kHead, kHead, kHeadRadius},    {"neck", kNeck, kHead, kNeckRadius},
      {"pelvis", kLeftHip, kRightHip, 0.10f}, {"belly", kPelvis, kSpine2, 0.12f},
      {"chest", kSpine2, kNeck, 0.12f},
  };
  static constexpr const char* kFingerNames[] = {"thumb", "index", "middle", "ring", "pinky"};
  for (const Side& s : kSides) {
    const std::string n = s.name;
    caps.push_back({n + "_upper_arm", s.shoulder, s.elbow, kUpperArmRadius});
    caps.push_back({n + "_forearm", s.elbow, s.wrist, (kElbowRadius + kWristRadius) / 2});
    caps.push_back({n + "_palm", s.wrist, s.middle1, kPalmHalfThickness * 1.5f});
    const int bases[] = {s.thumb1, s.index1, s.middle1, s.ring1, s.pinky1};
    for (int f = 0; f < 5; ++f) {
      const std::string fn = n + "_" + kFingerNames[f];
      caps.push_back({fn + "_proximal", bases[f], bases[f] + 1, kFingerRadius});
      caps.push_back({fn + "_middle", bases[f] + 1, bases[f] + 2, kFingerRadius});
      caps.push_back({fn + "_distal", bases[f] + 2, s.tips + f, kFingerRadius});
    }
    caps.push_back({n + "_thigh", s.hip, s.knee, (kThighRadius + kKneeRadius) / 2});
    caps.push_back({n + "_lower_leg", s.knee, s.ankle, (kKneeRadius + kAnkleRadius) / 2});
    caps.push_back({n + "_foot", s.ankle, s.foot, kAnkleRadius});
  }
  return caps;
}

std::vector<ContactSite> make_contact_sites(const Rest& rest) {
  SiteBuilder b(rest);
  add_head(b);
  add_torso(b);
  for (const Side& s : kSides) {
    add_arm(b, s);
    add_hand(b, s);
    add_leg(b, s);
  }
  return b.take();
}

}  // namespace fusion::body
