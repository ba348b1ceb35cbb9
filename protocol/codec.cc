#include "protocol/codec.h"

#include <cmath>
#include <cstring>
#include <optional>
#include <string_view>

#include "core/strings.h"
#include "fusion_generated.h"

namespace fusion::protocol {
namespace {

namespace w = fusion::wire;
namespace fb = flatbuffers;

Status bad(std::string_view where, std::string_view what) {
  return Status::error(ErrorCode::kInvalidArgument, cat(where, ": ", what));
}

bool finite(const Eigen::Vector3f& v) { return v.allFinite(); }

w::Vec3 to_wire(const Eigen::Vector3f& v) { return w::Vec3(v.x(), v.y(), v.z()); }
Eigen::Vector3f from_wire(const w::Vec3& v) { return {v.x(), v.y(), v.z()}; }
w::Pose3 to_wire(const RigidPose& p) {
  const Eigen::Quaternionf& q = p.orientation;
  return w::Pose3(to_wire(p.position), w::Quat(q.x(), q.y(), q.z(), q.w()));
}

// A pose from the wire: finite, with a quaternion of unit length within 1% (then normalised).
Result<RigidPose> from_wire(const w::Pose3* p, std::string_view field) {
  if (p == nullptr) return bad(field, "missing");
  RigidPose out;
  out.position = from_wire(p->position());
  const w::Quat& q = p->orientation();
  out.orientation = Eigen::Quaternionf(q.w(), q.x(), q.y(), q.z());
  if (!finite(out.position) || !out.orientation.coeffs().allFinite())
    return bad(field, "not a finite number");
  const float norm = out.orientation.norm();
  if (std::abs(norm - 1.0f) > 0.01f)
    return bad(field, cat("orientation is not a unit quaternion (length ", norm, ")"));
  out.orientation.normalize();
  return out;
}

template <size_t N>
Status read_vec3s(const fb::Vector<const w::Vec3*>* v, std::string_view field,
                  std::array<Eigen::Vector3f, N>* out) {
  if (v == nullptr) return bad(field, "missing");
  if (v->size() != N) return bad(field, cat(v->size(), " entries, expected ", N));
  for (fb::uoffset_t i = 0; i < v->size(); ++i) {
    (*out)[i] = from_wire(*v->Get(i));
    if (!finite((*out)[i])) return bad(field, cat("entry ", i, " is not a finite number"));
  }
  return ok_status();
}

template <size_t N>
Status read_vec3s(const fb::Vector<const w::Vec3*>* v, std::string_view field,
                  FixedVector<Eigen::Vector3f, N>* out) {
  out->clear();
  if (v == nullptr) return ok_status();
  if (v->size() > N) return bad(field, cat(v->size(), " entries, at most ", N));
  for (fb::uoffset_t i = 0; i < v->size(); ++i) {
    out->push_back(from_wire(*v->Get(i)));
    if (!finite(out->back())) return bad(field, cat("entry ", i, " is not a finite number"));
  }
  return ok_status();
}

Result<std::string> read_string(const fb::String* s, std::string_view field, const Limits& limits) {
  if (s == nullptr) return std::string();
  if (s->size() > limits.max_string)
    return bad(field, cat(s->size(), " bytes, at most ", limits.max_string));
  return s->str();
}

Status check_parts(uint32_t parts, std::string_view field) {
  if ((parts & ~kAllParts) != 0) return bad(field, cat("unknown part flags 0x", parts));
  return ok_status();
}

Result<Message> read(const w::SessionOpen& m, const Limits& limits) {
  SessionOpen out;
  FUSION_ASSIGN_OR_RETURN(out.client_name,
                          read_string(m.client_name(), "SessionOpen.client_name", limits));
  FUSION_ASSIGN_OR_RETURN(out.token, read_string(m.token(), "SessionOpen.token", limits));
  FUSION_ASSIGN_OR_RETURN(out.session, read_string(m.session(), "SessionOpen.session", limits));
  out.body_height_m = m.body_height_m();
  if (!std::isfinite(out.body_height_m) || out.body_height_m < 0 || out.body_height_m > 3)
    return bad("SessionOpen.body_height_m", cat(out.body_height_m, " is not in [0, 3] m"));
  out.inputs = static_cast<uint32_t>(m.inputs());
  FUSION_RETURN_IF_ERROR(check_parts(out.inputs, "SessionOpen.inputs"));
  return Message(std::move(out));
}

Status read_hand(const fb::Vector<const w::Pose3*>* v, std::string_view field,
                 std::array<RigidPose, kNumOpenXrJoints>* out) {
  if (v == nullptr) return bad(field, "missing while its part is flagged valid");
  if (v->size() != kNumOpenXrJoints)
    return bad(field, cat(v->size(), " joints, expected ", kNumOpenXrJoints));
  for (fb::uoffset_t i = 0; i < v->size(); ++i) {
    FUSION_ASSIGN_OR_RETURN((*out)[i], from_wire(v->Get(i), cat(field, "[", i, "]")));
  }
  return ok_status();
}

// Whether the frame can be a person: inside the room, hands within reach of the head, fingers
// within reach of their wrist (the wrist pose, else the hand's wrist joint).
Status check_body(const TrackerFrame& f, const Limits& limits) {
  constexpr int kWristJoint = 1;  // XR_HAND_JOINT_WRIST_EXT
  const auto distance = [](const Eigen::Vector3f& p, const Eigen::Vector3f& from) {
    return (p.cast<double>() - from.cast<double>()).norm();  // no overflow at 1e30
  };
  const auto far = [&](const Eigen::Vector3f& p, const Eigen::Vector3f& from, float limit_m) {
    return distance(p, from) > limit_m;
  };
  const auto where = [](const Eigen::Vector3f& p) {
    return cat("(", p.x(), ", ", p.y(), ", ", p.z(), ")");
  };
  const auto in_room = [&](const Eigen::Vector3f& p, const std::string& field) -> Status {
    if (!far(p, Eigen::Vector3f::Zero(), limits.room_radius_m)) return ok_status();
    return bad(field,
               cat("position ", where(p), " is ", distance(p, Eigen::Vector3f::Zero()),
                   " m from the origin, beyond ", "the room's ", limits.room_radius_m, " m"));
  };
  if (f.valid & kHead) FUSION_RETURN_IF_ERROR(in_room(f.head.position, "TrackerFrame.head"));
  const char* sides[2] = {"left", "right"};
  const uint32_t wrist_parts[2] = {kLeftWrist, kRightWrist};
  const uint32_t tip_parts[2] = {kLeftFingertips, kRightFingertips};
  const uint32_t joint_parts[2] = {kLeftHandJoints, kRightHandJoints};
  for (int side = 0; side < 2; ++side) {
    const auto& hand = side == 0 ? f.left_hand : f.right_hand;
    const bool joints = f.valid & joint_parts[side];
    std::optional<Eigen::Vector3f> wrist;
    std::string wrist_field;
    if (f.valid & wrist_parts[side]) {
      wrist = (side == 0 ? f.left_wrist : f.right_wrist).position;
      wrist_field = cat("TrackerFrame.", sides[side], "_wrist");
    } else if (joints) {
      wrist = hand[kWristJoint].position;
      wrist_field = cat("TrackerFrame.", sides[side], "_hand[", kWristJoint, "]");
    }
    if (!wrist) continue;
    FUSION_RETURN_IF_ERROR(in_room(*wrist, wrist_field));
    if ((f.valid & kHead) && far(*wrist, f.head.position, limits.max_wrist_reach_m)) {
      return bad(wrist_field, cat("position ", where(*wrist), " is ",
                                  distance(*wrist, f.head.position), " m from the head, beyond ",
                                  limits.max_wrist_reach_m, " m: not a person's hand"));
    }
    const auto near_wrist = [&](const Eigen::Vector3f& p, const std::string& field) -> Status {
      if (!far(p, *wrist, limits.max_finger_reach_m)) return ok_status();
      return bad(field, cat("position ", where(p), " is ", distance(p, *wrist), " m from ",
                            wrist_field, ", beyond ", limits.max_finger_reach_m, " m"));
    };
    if (f.valid & tip_parts[side]) {
      for (int i = 0; i < 5; ++i) {
        const int k = 5 * side + i;
        FUSION_RETURN_IF_ERROR(
            near_wrist(f.fingertips[k], cat("TrackerFrame.fingertips[", k, "]")));
      }
    }
    if (joints) {
      for (int i = 0; i < kNumOpenXrJoints; ++i) {
        FUSION_RETURN_IF_ERROR(
            near_wrist(hand[i].position, cat("TrackerFrame.", sides[side], "_hand[", i, "]")));
      }
    }
  }
  return ok_status();
}

Result<Message> read(const w::TrackerFrame& m, const Limits& limits) {
  TrackerFrame out;
  out.timestamp_us = m.timestamp_us();
  out.predicted_display_time_us = m.predicted_display_time_us();
  if (out.predicted_display_time_us != 0 &&
      (out.predicted_display_time_us < out.timestamp_us ||
       out.predicted_display_time_us - out.timestamp_us > kMaxLookAheadUs))
    return bad("TrackerFrame.predicted_display_time_us",
               cat(out.predicted_display_time_us, " is not in [timestamp_us, timestamp_us + ",
                   kMaxLookAheadUs, "] (timestamp_us ", out.timestamp_us, ")"));
  out.sequence = m.sequence();
  out.valid = static_cast<uint32_t>(m.valid());
  FUSION_RETURN_IF_ERROR(check_parts(out.valid, "TrackerFrame.valid"));
  if (out.valid & kHead) {
    FUSION_ASSIGN_OR_RETURN(out.head, from_wire(m.head(), "TrackerFrame.head"));
  }
  if (out.valid & kLeftWrist) {
    FUSION_ASSIGN_OR_RETURN(out.left_wrist, from_wire(m.left_wrist(), "TrackerFrame.left_wrist"));
  }
  if (out.valid & kRightWrist) {
    FUSION_ASSIGN_OR_RETURN(out.right_wrist,
                            from_wire(m.right_wrist(), "TrackerFrame.right_wrist"));
  }
  if (out.valid & kFingertipParts) {
    FUSION_RETURN_IF_ERROR(read_vec3s(m.fingertips(), "TrackerFrame.fingertips", &out.fingertips));
  }
  if (out.valid & kLeftHandJoints) {
    FUSION_RETURN_IF_ERROR(read_hand(m.left_hand(), "TrackerFrame.left_hand", &out.left_hand));
  }
  if (out.valid & kRightHandJoints) {
    FUSION_RETURN_IF_ERROR(read_hand(m.right_hand(), "TrackerFrame.right_hand", &out.right_hand));
  }
  FUSION_RETURN_IF_ERROR(check_body(out, limits));
  return Message(std::move(out));
}

Result<Message> read(const w::PoseFrame& m, const Limits& limits) {
  PoseFrame out;
  FUSION_ASSIGN_OR_RETURN(out.session, read_string(m.session(), "PoseFrame.session", limits));
  out.timestamp_us = m.timestamp_us();
  out.sequence = m.sequence();
  const auto vec = [](const w::Vec3* v, std::string_view field) -> Result<Eigen::Vector3f> {
    if (v == nullptr) return Eigen::Vector3f::Zero().eval();
    const Eigen::Vector3f value = from_wire(*v);
    if (!finite(value)) return bad(field, "not a finite number");
    return value;
  };
  FUSION_ASSIGN_OR_RETURN(out.translation, vec(m.translation(), "PoseFrame.translation"));
  FUSION_ASSIGN_OR_RETURN(out.global_orient, vec(m.global_orient(), "PoseFrame.global_orient"));
  FUSION_ASSIGN_OR_RETURN(out.jaw_pose, vec(m.jaw_pose(), "PoseFrame.jaw_pose"));
  FUSION_ASSIGN_OR_RETURN(out.leye_pose, vec(m.leye_pose(), "PoseFrame.leye_pose"));
  FUSION_ASSIGN_OR_RETURN(out.reye_pose, vec(m.reye_pose(), "PoseFrame.reye_pose"));
  FUSION_RETURN_IF_ERROR(read_vec3s(m.body_pose(), "PoseFrame.body_pose", &out.body_pose));
  FUSION_RETURN_IF_ERROR(
      read_vec3s(m.left_hand_pose(), "PoseFrame.left_hand_pose", &out.left_hand_pose));
  FUSION_RETURN_IF_ERROR(
      read_vec3s(m.right_hand_pose(), "PoseFrame.right_hand_pose", &out.right_hand_pose));
  FUSION_RETURN_IF_ERROR(read_vec3s(m.joints(), "PoseFrame.joints", &out.joints));
  FUSION_RETURN_IF_ERROR(read_vec3s(m.targets(), "PoseFrame.targets", &out.targets));
  if (const w::Timings* t = m.timings()) {
    out.timings = {t->received_us(), t->correct_us(), t->window_age_us(), t->solve_us(),
                   t->steps()};
  }
  out.body_height_m = m.body_height_m();
  if (!std::isfinite(out.body_height_m) || out.body_height_m < 0 || out.body_height_m > 3)
    return bad("PoseFrame.body_height_m", cat(out.body_height_m, " is not in [0, 3] m"));
  out.display_time_us = m.display_time_us();
  return Message(std::move(out));
}

Result<Message> read(const w::Envelope& envelope, const Limits& limits) {
  // The verifier accepts a union whose type is set and whose table is absent.
  if (envelope.message_type() != w::Message::NONE && envelope.message() == nullptr)
    return bad("Envelope.message",
               cat("missing (the type says ", w::EnumNameMessage(envelope.message_type()), ")"));
  switch (envelope.message_type()) {
    case w::Message::SessionOpen:
      return read(*envelope.message_as_SessionOpen(), limits);
    case w::Message::TrackerFrame:
      return read(*envelope.message_as_TrackerFrame(), limits);
    case w::Message::PoseFrame:
      return read(*envelope.message_as_PoseFrame(), limits);
    case w::Message::Error: {
      const w::Error& m = *envelope.message_as_Error();
      ErrorMessage out;
      out.code = static_cast<WireError>(m.code());
      FUSION_ASSIGN_OR_RETURN(out.text, read_string(m.text(), "Error.text", limits));
      return Message(std::move(out));
    }
    case w::Message::Close: {
      Close out;
      FUSION_ASSIGN_OR_RETURN(
          out.reason, read_string(envelope.message_as_Close()->reason(), "Close.reason", limits));
      out.reconnect = envelope.message_as_Close()->reconnect();
      return Message(std::move(out));
    }
    case w::Message::Subscribe: {
      Subscribe out;
      if (const auto* s = envelope.message_as_Subscribe()->sessions()) {
        if (s->size() > limits.max_sessions)
          return bad("Subscribe.sessions",
                     cat(s->size(), " entries, at most ", limits.max_sessions));
        for (const fb::String* id : *s) {
          FUSION_ASSIGN_OR_RETURN(std::string name, read_string(id, "Subscribe.sessions", limits));
          out.sessions.push_back(std::move(name));
        }
      }
      return Message(std::move(out));
    }
    case w::Message::SessionList: {
      SessionList out;
      if (const auto* s = envelope.message_as_SessionList()->sessions()) {
        if (s->size() > limits.max_sessions)
          return bad("SessionList.sessions",
                     cat(s->size(), " entries, at most ", limits.max_sessions));
        for (const w::SessionInfo* info : *s) {
          SessionInfo i;
          FUSION_ASSIGN_OR_RETURN(i.session,
                                  read_string(info->session(), "SessionInfo.session", limits));
          FUSION_ASSIGN_OR_RETURN(
              i.client_name, read_string(info->client_name(), "SessionInfo.client_name", limits));
          i.inputs = static_cast<uint32_t>(info->inputs());
          i.frames = info->frames();
          i.body_height_m = info->body_height_m();
          if (!std::isfinite(i.body_height_m) || i.body_height_m < 0 || i.body_height_m > 3)
            return bad("SessionInfo.body_height_m", cat(i.body_height_m, " is not in [0, 3] m"));
          i.height_estimated = info->height_estimated();
          out.sessions.push_back(std::move(i));
        }
      }
      return Message(std::move(out));
    }
    case w::Message::Action: {
      const w::Action& m = *envelope.message_as_Action();
      Action out;
      FUSION_ASSIGN_OR_RETURN(out.name, read_string(m.name(), "Action.name", limits));
      if (out.name.empty()) return bad("Action.name", "empty");
      out.delay_s = m.delay_s();
      if (!std::isfinite(out.delay_s) || out.delay_s < 0 || out.delay_s > kMaxActionDelayS)
        return bad("Action.delay_s", cat(out.delay_s, " not in [0, ", kMaxActionDelayS, "] s"));
      return Message(std::move(out));
    }
    case w::Message::NONE:
      return bad("Envelope.message", "empty");
  }
  return bad("Envelope.message",
             cat("unknown message type ", static_cast<int>(envelope.message_type()),
                 " (a newer client?)"));
}

// Builders, one per message.
struct Writer {
  fb::FlatBufferBuilder& b;

  fb::Offset<void> operator()(const SessionOpen& m) {
    const auto name = b.CreateString(m.client_name), token = b.CreateString(m.token),
               session = b.CreateString(m.session);
    return w::CreateSessionOpen(b, name, token, m.body_height_m, static_cast<w::Parts>(m.inputs),
                                session)
        .Union();
  }
  fb::Offset<void> operator()(const TrackerFrame& m) {
    fb::Offset<fb::Vector<const w::Vec3*>> tips;
    fb::Offset<fb::Vector<const w::Pose3*>> left, right;
    if (m.valid & kFingertipParts) {
      std::array<w::Vec3, kNumFingertips> v;
      for (int i = 0; i < kNumFingertips; ++i) v[i] = to_wire(m.fingertips[i]);
      tips = b.CreateVectorOfStructs(v.data(), v.size());
    }
    const auto hand = [&](const std::array<RigidPose, kNumOpenXrJoints>& joints) {
      std::array<w::Pose3, kNumOpenXrJoints> v;
      for (int i = 0; i < kNumOpenXrJoints; ++i) v[i] = to_wire(joints[i]);
      return b.CreateVectorOfStructs(v.data(), v.size());
    };
    if (m.valid & kLeftHandJoints) left = hand(m.left_hand);
    if (m.valid & kRightHandJoints) right = hand(m.right_hand);
    const w::Pose3 head = to_wire(m.head), lw = to_wire(m.left_wrist), rw = to_wire(m.right_wrist);
    w::TrackerFrameBuilder t(b);
    t.add_timestamp_us(m.timestamp_us);
    if (m.predicted_display_time_us != 0)
      t.add_predicted_display_time_us(m.predicted_display_time_us);
    t.add_sequence(m.sequence);
    t.add_valid(static_cast<w::Parts>(m.valid));
    if (m.valid & kHead) t.add_head(&head);
    if (m.valid & kLeftWrist) t.add_left_wrist(&lw);
    if (m.valid & kRightWrist) t.add_right_wrist(&rw);
    if (!tips.IsNull()) t.add_fingertips(tips);
    if (!left.IsNull()) t.add_left_hand(left);
    if (!right.IsNull()) t.add_right_hand(right);
    return t.Finish().Union();
  }
  // Written in place in the builder's buffer, no temporary vector. (Not through
  // CreateUninitializedVectorOfStructs, which aligns to the struct's size, 12, not its
  // alignment: 13 targets made a buffer the verifier refused.)
  template <typename Range>
  fb::Offset<fb::Vector<const w::Vec3*>> vec3s(const Range& r) {
    return b.CreateVectorOfStructs<w::Vec3>(
        r.size(), [](size_t i, w::Vec3* out, const Range* range) { *out = to_wire((*range)[i]); },
        &r);
  }
  fb::Offset<void> operator()(const PoseFrame& m) {
    const auto session = b.CreateString(m.session);
    const auto body = vec3s(m.body_pose), lh = vec3s(m.left_hand_pose),
               rh = vec3s(m.right_hand_pose), joints = vec3s(m.joints), targets = vec3s(m.targets);
    const auto timings =
        w::CreateTimings(b, m.timings.received_us, m.timings.correct_us, m.timings.window_age_us,
                         m.timings.solve_us, m.timings.steps);
    const w::Vec3 t = to_wire(m.translation), g = to_wire(m.global_orient),
                  jaw = to_wire(m.jaw_pose), le = to_wire(m.leye_pose), re = to_wire(m.reye_pose);
    return w::CreatePoseFrame(b, session, m.timestamp_us, m.sequence, &t, &g, body, &jaw, &le, &re,
                              lh, rh, joints, timings, targets, m.body_height_m, m.display_time_us)
        .Union();
  }
  fb::Offset<void> operator()(const ErrorMessage& m) {
    return w::CreateError(b, static_cast<w::ErrorCode>(m.code), b.CreateString(m.text)).Union();
  }
  fb::Offset<void> operator()(const Close& m) {
    return w::CreateClose(b, b.CreateString(m.reason), m.reconnect).Union();
  }
  fb::Offset<void> operator()(const Subscribe& m) {
    return w::CreateSubscribe(b, b.CreateVectorOfStrings(m.sessions)).Union();
  }
  fb::Offset<void> operator()(const SessionList& m) {
    std::vector<fb::Offset<w::SessionInfo>> infos;
    for (const SessionInfo& i : m.sessions) {
      infos.push_back(w::CreateSessionInfo(
          b, b.CreateString(i.session), b.CreateString(i.client_name),
          static_cast<w::Parts>(i.inputs), i.frames, i.body_height_m, i.height_estimated));
    }
    return w::CreateSessionList(b, b.CreateVector(infos)).Union();
  }
  fb::Offset<void> operator()(const Action& m) {
    return w::CreateAction(b, b.CreateString(m.name), m.delay_s).Union();
  }
};

w::Message type_of(const Message& m) {
  switch (m.index()) {
    case 0:
      return w::Message::SessionOpen;
    case 1:
      return w::Message::TrackerFrame;
    case 2:
      return w::Message::PoseFrame;
    case 3:
      return w::Message::Error;
    case 4:
      return w::Message::Close;
    case 5:
      return w::Message::Subscribe;
    case 6:
      return w::Message::SessionList;
    default:
      return w::Message::Action;
  }
}

}  // namespace

const char* message_name(const Message& message) { return w::EnumNameMessage(type_of(message)); }

Result<Message> decode(std::span<const uint8_t> bytes, const Limits& limits) {
  if (bytes.size() > limits.max_bytes)
    return bad("message", cat(bytes.size(), " bytes, at most ", limits.max_bytes));
  if (bytes.size() < 8 || !w::EnvelopeBufferHasIdentifier(bytes.data()))
    return bad("message", "not a fusion message (no FSN1 identifier)");
  // The verifier wants the buffer aligned as it was built; received bytes may not be.
  std::vector<uint8_t> aligned;
  const uint8_t* data = bytes.data();
  if (reinterpret_cast<uintptr_t>(data) % alignof(std::max_align_t) != 0) {
    aligned.assign(bytes.begin(), bytes.end());
    data = aligned.data();
  }
  fb::Verifier verifier(data, bytes.size(), limits.max_depth, limits.max_tables);
  if (!w::VerifyEnvelopeBuffer(verifier))
    return bad("message", "the FlatBuffers verifier rejected it (truncated or corrupt)");
  return read(*w::GetEnvelope(data), limits);
}

std::vector<uint8_t> encode(const Message& message) {
  // One builder a thread, cleared and reused: its buffer grows to the largest message once.
  thread_local fb::FlatBufferBuilder b(1024);
  b.Clear();
  const fb::Offset<void> body = std::visit(Writer{b}, message);
  w::FinishEnvelopeBuffer(b, w::CreateEnvelope(b, type_of(message), body));
  return {b.GetBufferPointer(), b.GetBufferPointer() + b.GetSize()};
}

}  // namespace fusion::protocol
