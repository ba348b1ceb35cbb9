#include "data/default_body_derivation.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <sstream>
#include <vector>

#include "core/strings.h"
#include "data/bvh.h"

namespace fusion::data {
namespace {

namespace fs = std::filesystem;
using Eigen::Vector3d;
using namespace body;

constexpr double kCentimetre = 0.01;
constexpr double kDecimetre = 0.1;
// Distal phalanx (DIP to fingertip) as a fraction of the middle phalanx; anthropometric estimate.
constexpr double kDistalToMiddleRatio = 0.85;
// Face joints relative to the head joint, metres (anthropometric estimates; the captures have no
// face joints).
const Vector3d kJawFromHead(0, 0.02, 0.03);
const Vector3d kLeftEyeFromHead(0.032, 0.09, 0.075);

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

Result<int> joint_index(const BvhMotion& m, std::string_view name, const std::string& file) {
  const int j = m.find(name);
  if (j < 0) return Status::error(ErrorCode::kNotFound, cat("'", file, "': no joint '", name, "'"));
  return j;
}

struct BodyMeasures {
  // Averaged over takes, metres.
  Vector3d hip_in_hips = Vector3d::Zero();      // left hip joint from the pelvis, SMPL-X axes
  Vector3d collar_in_chest = Vector3d::Zero();  // left collar from the chest joint, SMPL-X axes
  double spine = 0, chest = 0, neck = 0, head = 0;
  double clavicle = 0, upper_arm = 0, forearm = 0, thigh = 0, shin = 0, foot = 0;
  std::vector<double> foot_pitch;     // radians, planted-foot frames
  std::vector<double> shoulder_span;  // metres between the shoulder joints, every frame
  int takes = 0;
};

// Maps a vector from a frame whose `up` and `left` axes are known into SMPL-X's rest axes.
Vector3d to_smplx_axes(const Vector3d& v, Vector3d up, Vector3d left) {
  up.normalize();
  left = (left - left.dot(up) * up).normalized();
  const Vector3d forward = left.cross(up);  // +X left, +Y up => +Z forward
  return {v.dot(left), v.dot(up), v.dot(forward)};
}

Status measure_body_take(const std::string& file, BodyMeasures* m) {
  FUSION_ASSIGN_OR_RETURN(const BvhMotion bvh, BvhMotion::read(file));
  auto off = [&](std::string_view name) -> Result<Vector3d> {
    FUSION_ASSIGN_OR_RETURN(const int j, joint_index(bvh, name, file));
    return Vector3d(bvh.joints()[static_cast<size_t>(j)].offset * kCentimetre);
  };
  FUSION_ASSIGN_OR_RETURN(const Vector3d spine, off("Spine"));
  FUSION_ASSIGN_OR_RETURN(const Vector3d chest, off("Chest"));
  FUSION_ASSIGN_OR_RETURN(const Vector3d neck, off("Neck"));
  FUSION_ASSIGN_OR_RETURN(const Vector3d head, off("Head"));
  FUSION_ASSIGN_OR_RETURN(const Vector3d leg_l, off("UpperLeg_L"));
  FUSION_ASSIGN_OR_RETURN(const Vector3d leg_r, off("UpperLeg_R"));
  FUSION_ASSIGN_OR_RETURN(const Vector3d shoulder_l, off("Shoulder_L"));
  FUSION_ASSIGN_OR_RETURN(const Vector3d shoulder_r, off("Shoulder_R"));

  // Rigid offsets within the hips and chest frames, axes identified by the spine and the
  // left-right pairs.
  m->hip_in_hips += to_smplx_axes(leg_l, spine, leg_l - leg_r);
  m->collar_in_chest += to_smplx_axes(shoulder_l, neck, shoulder_l - shoulder_r);
  m->spine += spine.norm();
  m->chest += chest.norm();
  m->neck += neck.norm();
  m->head += head.norm();
  // Bone lengths, averaged over both sides.
  auto both = [&](std::string_view l, std::string_view r) -> Result<double> {
    FUSION_ASSIGN_OR_RETURN(const Vector3d a, off(l));
    FUSION_ASSIGN_OR_RETURN(const Vector3d b, off(r));
    return (a.norm() + b.norm()) / 2;
  };
  FUSION_ASSIGN_OR_RETURN(const double clavicle, both("UpperArm_L", "UpperArm_R"));
  FUSION_ASSIGN_OR_RETURN(const double upper_arm, both("LowerArm_L", "LowerArm_R"));
  FUSION_ASSIGN_OR_RETURN(const double forearm, both("Hand_L", "Hand_R"));
  FUSION_ASSIGN_OR_RETURN(const double thigh, both("LowerLeg_L", "LowerLeg_R"));
  FUSION_ASSIGN_OR_RETURN(const double shin, both("Foot_L", "Foot_R"));
  FUSION_ASSIGN_OR_RETURN(const double foot, both("Toes_L", "Toes_R"));
  m->clavicle += clavicle;
  m->upper_arm += upper_arm;
  m->forearm += forearm;
  m->thigh += thigh;
  m->shin += shin;
  m->foot += foot;

  // Foot pitch at rest: ankle-to-toe drop on frames where the foot is planted (both joints
  // slower than 0.5 cm per frame).
  std::vector<Eigen::Isometry3d> world, previous;
  for (const char* side : {"_L", "_R"}) {
    FUSION_ASSIGN_OR_RETURN(const int ankle, joint_index(bvh, cat("Foot", side), file));
    FUSION_ASSIGN_OR_RETURN(const int toe, joint_index(bvh, cat("Toes", side), file));
    FUSION_ASSIGN_OR_RETURN(const int arm_l, joint_index(bvh, "UpperArm_L", file));
    FUSION_ASSIGN_OR_RETURN(const int arm_r, joint_index(bvh, "UpperArm_R", file));
    for (int f = 0; f < bvh.num_frames(); ++f) {
      bvh.world_transforms(f, &world);
      m->shoulder_span.push_back((world[arm_l].translation() - world[arm_r].translation()).norm() *
                                 kCentimetre);
      if (f > 0) {
        const double va = (world[ankle].translation() - previous[ankle].translation()).norm();
        const double vt = (world[toe].translation() - previous[toe].translation()).norm();
        if (va < 0.5 && vt < 0.5) {
          const Vector3d d = (world[toe].translation() - world[ankle].translation()) * kCentimetre;
          m->foot_pitch.push_back(std::asin(std::clamp(-d.y() / d.norm(), -1.0, 1.0)));
        }
      }
      previous = world;
    }
  }
  ++m->takes;
  return ok_status();
}

struct HandMeasures {
  // Right hand, SMPL-X axes, metres, relative to the wrist; averaged over files.
  std::array<Vector3d, 4> knuckle, proximal, middle;  // index, middle, ring, pinky
  Vector3d thumb_base = Vector3d::Zero();
  Vector3d thumb_direction = Vector3d::Zero();
  double thumb_metacarpal = 0, thumb_proximal = 0;
  double flexion_y = 0;  // mean index curl height over the knuckle: < 0 when palm faces -Y
  int files = 0;
  int reflected = 0;  // files whose coordinates were left-handed
};

Status measure_hand_file(const std::string& file, bool left, HandMeasures* h) {
  FUSION_ASSIGN_OR_RETURN(const BvhMotion bvh, BvhMotion::read(file));
  static constexpr const char* kFingers[] = {"INDEX", "MIDDLE", "RING", "PINKY"};
  auto off = [&](const std::string& name) -> Result<Vector3d> {
    FUSION_ASSIGN_OR_RETURN(const int j, joint_index(bvh, name, file));
    return Vector3d(bvh.joints()[static_cast<size_t>(j)].offset * kDecimetre);
  };
  std::array<Vector3d, 4> mcp, pip, dip;
  for (int f = 0; f < 4; ++f) {
    const std::string n = kFingers[f];
    FUSION_ASSIGN_OR_RETURN(mcp[f], off(n + "_MCP"));
    FUSION_ASSIGN_OR_RETURN(pip[f], off(n + "_PIP_FE"));
    FUSION_ASSIGN_OR_RETURN(dip[f], off(n + "_DIP_FE"));
  }
  // Hand axes: fingers along `axis` (-X right, +X left in SMPL-X), index towards +Z.
  const Vector3d axis = (mcp[0] + mcp[1] + mcp[2] + mcp[3]).normalized();
  const Vector3d lateral0 = mcp[0] - mcp[3];
  const Vector3d lateral = (lateral0 - lateral0.dot(axis) * axis).normalized();
  const Vector3d x = left ? axis : Vector3d(-axis);
  const Vector3d z = lateral;
  const Vector3d y = z.cross(x);
  FUSION_ASSIGN_OR_RETURN(const int j_wrist, joint_index(bvh, "WRIST", file));
  FUSION_ASSIGN_OR_RETURN(const int j_index3, joint_index(bvh, "INDEX_DIP_FE", file));
  FUSION_ASSIGN_OR_RETURN(const int j_index1, joint_index(bvh, "INDEX_MCP", file));
  std::vector<Eigen::Isometry3d> world;
  // Handedness of the file's coordinates: with the axes above, a right-handed capture curls its
  // fingers towards -Y (palm down). The ManipNet files come from Unity, which is left-handed;
  // those are reflected (y -> -y in these axes).
  double curl = 0;
  for (int f = 0; f < bvh.num_frames(); ++f) {
    bvh.world_transforms(f, &world);
    const Eigen::Isometry3d inv = world[j_wrist].inverse();
    curl += (inv * world[j_index3].translation() - inv * world[j_index1].translation()).dot(y);
  }
  const bool reflect = curl > 0;
  h->reflected += reflect ? 1 : 0;
  // Into SMPL-X axes; a left hand is mirrored (x -> -x) into the right hand's.
  auto map = [&](const Vector3d& v) {
    Vector3d s(v.dot(x), v.dot(y), v.dot(z));
    if (reflect) s.y() = -s.y();
    if (left) s.x() = -s.x();
    return s;
  };
  for (int f = 0; f < 4; ++f) {
    h->knuckle[f] += map(mcp[f]);
    h->proximal[f] += map(pip[f]);
    h->middle[f] += map(dip[f]);
  }
  FUSION_ASSIGN_OR_RETURN(const Vector3d cmc, off("THUMB_CMC_FE"));
  h->thumb_base += map(cmc);
  FUSION_ASSIGN_OR_RETURN(const Vector3d ip_offset, off("THUMB_IP_FE"));
  h->thumb_proximal += ip_offset.norm();

  // Thumb chain over all frames, with the wrist held at the identity.
  FUSION_ASSIGN_OR_RETURN(const int j_cmc, joint_index(bvh, "THUMB_CMC_FE", file));
  FUSION_ASSIGN_OR_RETURN(const int j_mcp, joint_index(bvh, "THUMB_MCP_FE", file));
  FUSION_ASSIGN_OR_RETURN(const int j_ip, joint_index(bvh, "THUMB_IP_FE", file));
  Vector3d direction = Vector3d::Zero();
  double metacarpal = 0, flexion = 0;
  for (int f = 0; f < bvh.num_frames(); ++f) {
    bvh.world_transforms(f, &world);
    const Eigen::Isometry3d inv = world[j_wrist].inverse();
    const Vector3d p_cmc = inv * world[j_cmc].translation();
    const Vector3d p_mcp = inv * world[j_mcp].translation();
    const Vector3d p_ip = inv * world[j_ip].translation();
    direction += map(p_ip - p_cmc).normalized();
    metacarpal += (p_mcp - p_cmc).norm() * kDecimetre;
    flexion +=
        map((inv * world[j_index3].translation()) - (inv * world[j_index1].translation())).y();
  }
  h->thumb_direction += direction.normalized();
  h->thumb_metacarpal += metacarpal / bvh.num_frames();
  h->flexion_y += flexion * kDecimetre / bvh.num_frames();
  ++h->files;
  return ok_status();
}

std::vector<std::string> sorted_files(const fs::path& dir, std::string_view suffix) {
  std::vector<std::string> files;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    if (entry.is_regular_file() && entry.path().string().ends_with(suffix))
      files.push_back(entry.path().string());
  }
  std::sort(files.begin(), files.end());
  return files;
}

}  // namespace

Result<DefaultBodyDerivation> derive_default_body(const DefaultBodyDerivationParams& params) {
  // Body measures from the Bandai-Namco takes.
  const fs::path body_dir = fs::path(params.bandai_dir) / "data";
  std::vector<std::string> takes = sorted_files(body_dir, ".bvh");
  if (takes.empty()) {
    return Status::error(ErrorCode::kNotFound,
                         cat("'", body_dir.string(), "': no .bvh files (unpack ",
                             "bandai2-bvh.tar.xz there first)"));
  }
  // An even spread over the sorted takes, so that every content and style is represented.
  if (static_cast<int>(takes.size()) > params.max_body_takes) {
    std::vector<std::string> spread;
    for (int i = 0; i < params.max_body_takes; ++i)
      spread.push_back(takes[static_cast<size_t>(i) * takes.size() / params.max_body_takes]);
    takes = std::move(spread);
  }
  BodyMeasures bm;
  for (const auto& take : takes) FUSION_RETURN_IF_ERROR(measure_body_take(take, &bm));
  const double n = bm.takes;

  // Hand measures from every ManipNet hand file.
  HandMeasures hm;
  // Eigen leaves vectors uninitialised: zero the sums.
  for (int f = 0; f < 4; ++f) {
    hm.knuckle[f].setZero();
    hm.proximal[f].setZero();
    hm.middle[f].setZero();
  }
  std::vector<fs::path> sessions;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(params.manipnet_dir, ec))
    if (entry.is_directory()) sessions.push_back(entry.path());
  std::sort(sessions.begin(), sessions.end());
  for (const auto& session : sessions) {
    for (const bool left : {false, true}) {
      const fs::path file = session / (left ? "leftHand.bvh" : "rightHand.bvh");
      if (fs::exists(file)) FUSION_RETURN_IF_ERROR(measure_hand_file(file.string(), left, &hm));
    }
  }
  if (hm.files == 0) {
    return Status::error(ErrorCode::kNotFound,
                         cat("'", params.manipnet_dir, "': no <object>/{left,right}Hand.bvh ",
                             "(unpack manipnet-hands.tar.xz there first)"));
  }
  const double nh = hm.files;
  if (hm.flexion_y / nh >= 0) {
    return Status::error(ErrorCode::kInternal,
                         "hand axes: fingers curl towards +Y, expected the palm to face -Y");
  }

  // Assemble the right side and the midline, then mirror the left side from the right.
  std::array<Vector3d, kNumKeypoints> p;
  p.fill(Vector3d::Zero());
  const Vector3d up = Vector3d::UnitY();
  const double pitch = median(bm.foot_pitch);
  const Vector3d hip = bm.hip_in_hips / n;
  const Vector3d collar = bm.collar_in_chest / n;
  const double spine = bm.spine / n, chest = bm.chest / n;

  p[kPelvis] = Vector3d::Zero();
  // SMPL-X has three spine joints where the capture has two: spine1 half way to the capture's
  // Spine, spine2 at Spine, spine3 at Chest.
  p[kSpine1] = 0.5 * spine * up;
  p[kSpine2] = spine * up;
  p[kSpine3] = (spine + chest) * up;
  p[kNeck] = p[kSpine3] + bm.neck / n * up;
  p[kHead] = p[kNeck] + bm.head / n * up;
  p[kJaw] = p[kHead] + kJawFromHead;
  p[kRightEye] =
      p[kHead] + Vector3d(-kLeftEyeFromHead.x(), kLeftEyeFromHead.y(), kLeftEyeFromHead.z());
  // Right side: -X. Legs straight down, arms straight out (T-pose), feet forward at the
  // measured pitch.
  const Vector3d right(-1, 0, 0);
  p[kRightHip] = Vector3d(-std::abs(hip.x()), hip.y(), hip.z());
  p[kRightKnee] = p[kRightHip] - bm.thigh / n * up;
  p[kRightAnkle] = p[kRightKnee] - bm.shin / n * up;
  p[kRightFoot] = p[kRightAnkle] + bm.foot / n * Vector3d(0, -std::sin(pitch), std::cos(pitch));
  p[kRightCollar] = p[kSpine3] + Vector3d(-std::abs(collar.x()), collar.y(), collar.z());
  p[kRightShoulder] = p[kRightCollar] + bm.clavicle / n * right;
  p[kRightElbow] = p[kRightShoulder] + bm.upper_arm / n * right;
  p[kRightWrist] = p[kRightElbow] + bm.forearm / n * right;

  // Right hand from the ManipNet measures: flat fingers as captured at zero rotation, fingertips
  // by extending the distal bone, the thumb along its mean captured direction.
  static constexpr int kFirst[] = {kRightIndex1, kRightMiddle1, kRightRing1, kRightPinky1};
  static constexpr int kTip[] = {kRightIndexTip, kRightMiddleTip, kRightRingTip, kRightPinkyTip};
  for (int f = 0; f < 4; ++f) {
    const Vector3d middle = hm.middle[f] / nh;
    p[kFirst[f]] = p[kRightWrist] + hm.knuckle[f] / nh;
    p[kFirst[f] + 1] = p[kFirst[f]] + hm.proximal[f] / nh;
    p[kFirst[f] + 2] = p[kFirst[f] + 1] + middle;
    p[kTip[f]] = p[kFirst[f] + 2] + kDistalToMiddleRatio * middle;
  }
  const Vector3d thumb_dir = hm.thumb_direction.normalized();
  p[kRightThumb1] = p[kRightWrist] + hm.thumb_base / nh;
  p[kRightThumb2] = p[kRightThumb1] + hm.thumb_metacarpal / nh * thumb_dir;
  p[kRightThumb3] = p[kRightThumb2] + hm.thumb_proximal / nh * thumb_dir;
  p[kRightThumbTip] = p[kRightThumb3] + kDistalToMiddleRatio * hm.thumb_proximal / nh * thumb_dir;

  const auto& mirror = mirrored_keypoints();
  const auto& names = keypoint_names();
  for (int k = 0; k < kNumKeypoints; ++k) {
    if (names[k].starts_with("left_")) {
      const Vector3d& r = p[mirror[k]];
      p[k] = Vector3d(-r.x(), r.y(), r.z());
    }
  }

  DefaultBodyDerivation out;
  for (int k = 0; k < kNumKeypoints; ++k) out.rest_positions[k] = p[k].cast<float>();
  std::ostringstream report;
  report << std::fixed << std::setprecision(4);
  report << "body takes: " << bm.takes << " (" << fs::path(takes.front()).filename().string()
         << " .. " << fs::path(takes.back()).filename().string() << ")\n"
         << "hand files: " << hm.files << " (" << hm.reflected << " left-handed, reflected)\n"
         << "pelvis->spine " << spine << " m, spine->chest " << chest << " m, chest->neck "
         << bm.neck / n << " m, neck->head " << bm.head / n << " m\n"
         << "left hip from pelvis (" << hip.x() << ", " << hip.y() << ", " << hip.z() << ") m\n"
         << "left collar from chest (" << collar.x() << ", " << collar.y() << ", " << collar.z()
         << ") m\n"
         << "clavicle " << bm.clavicle / n << " m, upper arm " << bm.upper_arm / n << " m, forearm "
         << bm.forearm / n << " m\n"
         << "thigh " << bm.thigh / n << " m, shin " << bm.shin / n << " m, foot " << bm.foot / n
         << " m, foot pitch " << pitch * 180 / M_PI << " deg over " << bm.foot_pitch.size()
         << " planted frames\n"
         << "shoulder span (median over frames) " << median(bm.shoulder_span) << " m\n"
         << "thumb metacarpal " << hm.thumb_metacarpal / nh << " m, index curl height "
         << hm.flexion_y / nh << " m (palm side is -Y)\n"
         << "wrist span " << (p[kLeftWrist] - p[kRightWrist]).norm() << " m, pelvis above ankles "
         << -p[kRightAnkle].y() << " m\n";
  out.report = report.str();
  return out;
}

std::string default_body_source(const DefaultBodyDerivation& derivation,
                                const std::string& command) {
  std::ostringstream s;
  s << "// clang-format off\n"
    << "// Generated by `" << command << "`; do not edit.\n"
    << "// Rest keypoints of the default body (model frame: Y up, facing +Z, T-pose, metres),\n"
    << "// derived from the shipped captures as runtime/body/README.md describes:\n";
  std::istringstream lines(derivation.report);
  for (std::string line; std::getline(lines, line);) s << "//   " << line << "\n";
  s << "#include \"body/body_model.h\"\n\n"
    << "namespace fusion::body {\n\n"
    << "const std::array<Eigen::Vector3f, kNumKeypoints>& default_rest_positions() {\n"
    << "  static const std::array<Eigen::Vector3f, kNumKeypoints> kRest = {{\n";
  s << std::fixed << std::setprecision(7);
  const auto& names = keypoint_names();
  for (int k = 0; k < kNumKeypoints; ++k) {
    const auto& v = derivation.rest_positions[k];
    s << "      {" << v.x() << "f, " << v.y() << "f, " << v.z() << "f},  // " << names[k] << "\n";
  }
  s << "  }};\n  return kRest;\n}\n\n}  // namespace fusion::body\n";
  return s.str();
}

}  // namespace fusion::data
