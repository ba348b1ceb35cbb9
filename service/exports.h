// Where poses go besides fusion's own transports: the VMC protocol (OSC over UDP) that Unity,
// Unreal (VMC4UE), VSeeFace-style apps and Blender add-ons read to drive an avatar, and a
// recording per session (.fsnrec, which `fusion-data convert` turns into BVH or AMASS-style .npz).
//
// VMC: every pose becomes /VMC/Ext/OK, /VMC/Ext/T, /VMC/Ext/Root/Pos and one /VMC/Ext/Bone/Pos
// per Unity humanoid bone (HumanBodyBones names, SMPL-X's 55 joints), local rotations against the
// T-pose, in Unity's left-handed axes (x mirrored: position (-x, y, z), quaternion
// (x, -y, -z, w)), in OSC bundles of at most kVmcMaxPacket bytes. One session drives the avatar:
// the one named, or else the first that sends a pose.
#pragma once

#include <netinet/in.h>

#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "body/body_model.h"
#include "core/status.h"
#include "protocol/messages.h"
#include "protocol/record.h"
#include "service/fanout.h"

namespace fusion::service {

inline constexpr size_t kVmcMaxPacket = 1200;  // under a typical MTU

// The Unity HumanBodyBones name of each SMPL-X joint ("Hips", "LeftUpperLeg", ...).
const std::array<std::string_view, body::kNumJoints>& unity_bone_names();

// The OSC packets (bundles) of one pose; `time_s` goes in /VMC/Ext/T.
std::vector<std::vector<uint8_t>> vmc_packets(const protocol::PoseFrame& pose,
                                              const body::BodyModel& body, float time_s);

// Sends the poses of one session to a VMC receiver (HOST:PORT, UDP). publish() never blocks:
// a datagram the socket cannot take is dropped and counted.
class VmcSink : public PoseSink {
 public:
  // `body` must outlive the sink.
  static Result<std::unique_ptr<VmcSink>> open(const std::string& target, std::string session,
                                               const body::BodyModel& body);
  ~VmcSink() override;
  void publish(const std::string& session, const PublishedPose& pose) override;

  uint64_t packets_sent() const;
  uint64_t packets_dropped() const;

 private:
  VmcSink() = default;
  int socket_ = -1;
  sockaddr_in to_{};
  const body::BodyModel* body_ = nullptr;
  mutable std::mutex mu_;
  std::string session_;  // the one driving the avatar; empty until the first pose
  uint64_t first_us_ = 0, sent_ = 0, dropped_ = 0;
};

// Appends every session's poses to DIR/<session>.fsnrec as they are published. Session ids are
// written into file names with anything but letters, digits, '-' and '_' replaced.
class RecordSink : public PoseSink {
 public:
  static Result<std::unique_ptr<RecordSink>> open(const std::string& dir);
  void publish(const std::string& session, const PublishedPose& pose) override;
  // The file a session's poses go to.
  std::string path_of(std::string_view session) const;

 private:
  explicit RecordSink(std::string dir) : dir_(std::move(dir)) {}
  std::string dir_;
  std::mutex mu_;
  std::map<std::string, protocol::RecordWriter> writers_;
};

}  // namespace fusion::service
