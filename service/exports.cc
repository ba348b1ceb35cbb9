#include "service/exports.h"

#include <arpa/inet.h>
#include <netdb.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

#include "body/skeleton.h"
#include "core/log.h"
#include "core/rotation.h"
#include "core/strings.h"
#include "protocol/codec.h"

namespace fusion::service {
namespace {

// OSC 1.0: big-endian 32-bit numbers, NUL-terminated strings padded to 4 bytes.
class OscWriter {
 public:
  void string(std::string_view s) {
    bytes_.insert(bytes_.end(), s.begin(), s.end());
    bytes_.push_back(0);
    while (bytes_.size() % 4) bytes_.push_back(0);
  }
  void int32(int32_t v) { u32(static_cast<uint32_t>(v)); }
  void float32(float v) {
    uint32_t u;
    std::memcpy(&u, &v, sizeof u);
    u32(u);
  }
  void u32(uint32_t v) {
    for (int shift = 24; shift >= 0; shift -= 8) bytes_.push_back(static_cast<uint8_t>(v >> shift));
  }
  std::vector<uint8_t>& bytes() { return bytes_; }

 private:
  std::vector<uint8_t> bytes_;
};

std::vector<uint8_t> bone_message(std::string_view address, std::string_view name,
                                  const Eigen::Vector3f& p, const Eigen::Quaternionf& q) {
  OscWriter w;
  w.string(address);
  w.string(",sfffffff");
  w.string(name);
  // Unity is left-handed: mirror x.
  for (float v : {-p.x(), p.y(), p.z(), q.x(), -q.y(), -q.z(), q.w()}) w.float32(v);
  return std::move(w.bytes());
}

Eigen::Quaternionf quaternion(const Eigen::Vector3f& axis_angle) {
  return Eigen::Quaternionf(axis_angle_to_matrix<float>(axis_angle)).normalized();
}

// Bundles ("#bundle", time tag 1 = immediately, then size-prefixed messages) of at most
// kVmcMaxPacket bytes.
std::vector<std::vector<uint8_t>> bundles(const std::vector<std::vector<uint8_t>>& messages) {
  std::vector<std::vector<uint8_t>> out;
  OscWriter b;
  auto begin = [&] {
    b = OscWriter();
    b.string("#bundle");
    b.u32(0);
    b.u32(1);
  };
  begin();
  const size_t empty = b.bytes().size();
  for (const auto& m : messages) {
    if (b.bytes().size() > empty && b.bytes().size() + 4 + m.size() > kVmcMaxPacket) {
      out.push_back(std::move(b.bytes()));
      begin();
    }
    b.int32(static_cast<int32_t>(m.size()));
    b.bytes().insert(b.bytes().end(), m.begin(), m.end());
  }
  if (b.bytes().size() > empty) out.push_back(std::move(b.bytes()));
  return out;
}

std::string safe_file_name(std::string_view session) {
  std::string out;
  for (char c : session)
    out += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_') ? c : '_';
  return out.empty() ? "_" : out;
}

}  // namespace

const std::array<std::string_view, body::kNumJoints>& unity_bone_names() {
  static const std::array<std::string_view, body::kNumJoints> names = [] {
    std::array<std::string_view, body::kNumJoints> n{};
    const std::string_view body_bones[] = {
        "Hips",          "LeftUpperLeg", "RightUpperLeg", "Spine",        "LeftLowerLeg",
        "RightLowerLeg", "Chest",        "LeftFoot",      "RightFoot",    "UpperChest",
        "LeftToes",      "RightToes",    "Neck",          "LeftShoulder", "RightShoulder",
        "Head",          "LeftUpperArm", "RightUpperArm", "LeftLowerArm", "RightLowerArm",
        "LeftHand",      "RightHand",    "Jaw",           "LeftEye",      "RightEye"};
    for (size_t i = 0; i < std::size(body_bones); ++i) n[i] = body_bones[i];
    // SMPL-X hands: index, middle, pinky, ring, thumb, three joints each.
    static const std::string_view fingers[2][15] = {
        {"LeftIndexProximal", "LeftIndexIntermediate", "LeftIndexDistal", "LeftMiddleProximal",
         "LeftMiddleIntermediate", "LeftMiddleDistal", "LeftLittleProximal",
         "LeftLittleIntermediate", "LeftLittleDistal", "LeftRingProximal", "LeftRingIntermediate",
         "LeftRingDistal", "LeftThumbProximal", "LeftThumbIntermediate", "LeftThumbDistal"},
        {"RightIndexProximal", "RightIndexIntermediate", "RightIndexDistal", "RightMiddleProximal",
         "RightMiddleIntermediate", "RightMiddleDistal", "RightLittleProximal",
         "RightLittleIntermediate", "RightLittleDistal", "RightRingProximal",
         "RightRingIntermediate", "RightRingDistal", "RightThumbProximal", "RightThumbIntermediate",
         "RightThumbDistal"}};
    for (int h = 0; h < 2; ++h)
      for (int j = 0; j < body::kNumHandJoints; ++j)
        n[static_cast<size_t>((h ? body::kRightIndex1 : body::kLeftIndex1) + j)] = fingers[h][j];
    return n;
  }();
  return names;
}

std::vector<std::vector<uint8_t>> vmc_packets(const protocol::PoseFrame& pose,
                                              const body::BodyModel& body, float time_s) {
  const auto local = protocol::joint_axis_angles(pose);
  std::vector<std::vector<uint8_t>> messages;
  {
    OscWriter ok;
    ok.string("/VMC/Ext/OK");
    ok.string(",i");
    ok.int32(1);
    messages.push_back(std::move(ok.bytes()));
    OscWriter t;
    t.string("/VMC/Ext/T");
    t.string(",f");
    t.float32(time_s);
    messages.push_back(std::move(t.bytes()));
  }
  messages.push_back(bone_message("/VMC/Ext/Root/Pos", "root", Eigen::Vector3f::Zero(),
                                  Eigen::Quaternionf::Identity()));
  const auto& offsets = body.rest_offsets();
  for (int j = 0; j < body::kNumJoints; ++j) {
    // Hips carry the world position (the pelvis joint); the other bones their rest offsets.
    const Eigen::Vector3f p =
        j == 0 ? (pose.joints.empty() ? Eigen::Vector3f(pose.translation + offsets[0])
                                      : pose.joints[0])
               : offsets[static_cast<size_t>(j)];
    messages.push_back(bone_message("/VMC/Ext/Bone/Pos", unity_bone_names()[static_cast<size_t>(j)],
                                    p, quaternion(local[static_cast<size_t>(j)])));
  }
  return bundles(messages);
}

Result<std::unique_ptr<VmcSink>> VmcSink::open(const std::string& target, std::string session,
                                               const body::BodyModel& body) {
  const size_t colon = target.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == target.size())
    return Status::error(
        ErrorCode::kInvalidArgument,
        cat("vmc: '", target, "' is not HOST:PORT (VMC receivers listen on 39539)"));
  const std::string host = target.substr(0, colon), port = target.substr(colon + 1);
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_DGRAM;
  addrinfo* found = nullptr;
  if (const int e = ::getaddrinfo(host.c_str(), port.c_str(), &hints, &found); e != 0)
    return Status::error(ErrorCode::kInvalidArgument,
                         cat("vmc: cannot resolve '", target, "': ", gai_strerror(e)));
  std::unique_ptr<VmcSink> s(new VmcSink());
  std::memcpy(&s->to_, found->ai_addr, sizeof s->to_);
  ::freeaddrinfo(found);
  s->socket_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (s->socket_ < 0)
    return Status::error(ErrorCode::kIoError, cat("vmc: socket: ", std::strerror(errno)));
  s->session_ = std::move(session);
  s->body_ = &body;
  log::info("vmc", "sending poses of ", s->session_.empty() ? "the first session" : s->session_,
            " to ", target);
  return s;
}

VmcSink::~VmcSink() {
  if (socket_ >= 0) ::close(socket_);
}

void VmcSink::publish(const std::string& session, const PublishedPose& pose) {
  const protocol::PoseFrame& frame = pose.frame;
  std::lock_guard lock(mu_);
  if (session_.empty()) session_ = session;
  if (session != session_) return;
  if (first_us_ == 0) first_us_ = frame.timestamp_us;
  const float t = static_cast<float>(static_cast<double>(frame.timestamp_us - first_us_) * 1e-6);
  for (const auto& packet : vmc_packets(frame, *body_, t)) {
    const ssize_t n = ::sendto(socket_, packet.data(), packet.size(), MSG_DONTWAIT,
                               reinterpret_cast<const sockaddr*>(&to_), sizeof to_);
    (n == static_cast<ssize_t>(packet.size()) ? sent_ : dropped_) += 1;
  }
}

uint64_t VmcSink::packets_sent() const {
  std::lock_guard lock(mu_);
  return sent_;
}

uint64_t VmcSink::packets_dropped() const {
  std::lock_guard lock(mu_);
  return dropped_;
}

Result<std::unique_ptr<RecordSink>> RecordSink::open(const std::string& dir) {
  std::error_code e;
  std::filesystem::create_directories(dir, e);
  if (e || !std::filesystem::is_directory(dir))
    return Status::error(ErrorCode::kIoError,
                         cat("record_dir '", dir, "': cannot create: ", e.message()));
  log::info("record", "recording every session's poses under ", dir);
  return std::unique_ptr<RecordSink>(new RecordSink(dir));
}

std::string RecordSink::path_of(std::string_view session) const {
  return cat(dir_, "/", safe_file_name(session), ".fsnrec");
}

void RecordSink::publish(const std::string& session, const PublishedPose& pose) {
  std::lock_guard lock(mu_);
  auto it = writers_.find(session);
  if (it == writers_.end()) {
    Result<protocol::RecordWriter> w = protocol::RecordWriter::open(path_of(session));
    if (!w.ok()) {
      log::warning("record", w.status().message());
      return;
    }
    it = writers_.emplace(session, std::move(w).value()).first;
  }
  // The pose's own timestamp orders the records (the client's clock, microseconds).
  if (Status s = it->second.write(pose.frame.timestamp_us, *pose.bytes); !s.ok())
    log::warning("record", s.message());
}

}  // namespace fusion::service
