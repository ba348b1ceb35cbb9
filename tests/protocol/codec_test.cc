#include "protocol/codec.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "fusion_generated.h"
#include "protocol/record.h"
#include "support/temp_dir.h"

namespace fusion::protocol {
namespace {

namespace w = fusion::wire;

TrackerFrame full_frame() {
  TrackerFrame f;
  f.timestamp_us = 123456789;
  f.sequence = 42;
  f.valid = kAllParts;
  f.head.position = {0.1f, 1.6f, 0.2f};
  f.head.orientation = Eigen::Quaternionf(Eigen::AngleAxisf(0.3f, Eigen::Vector3f::UnitY()));
  f.left_wrist.position = {0.4f, 1.1f, 0.1f};
  f.right_wrist.position = {-0.4f, 1.1f, 0.1f};
  for (int i = 0; i < 5; ++i) {  // a hand's breadth from their wrists
    f.fingertips[i] = Eigen::Vector3f(0.45f + 0.01f * i, 1, 0.1f);
    f.fingertips[5 + i] = Eigen::Vector3f(-0.45f - 0.01f * i, 1, 0.1f);
  }
  for (int j = 0; j < kNumOpenXrJoints; ++j) {
    f.left_hand[j].position = Eigen::Vector3f(0.5f, 1, 0.001f * j);
    f.right_hand[j].position = Eigen::Vector3f(-0.5f, 1, 0.002f * j);
  }
  return f;
}

TEST(Codec, TrackerFrameRoundTrips) {
  const TrackerFrame in = full_frame();
  const std::vector<uint8_t> bytes = encode(in);
  Result<Message> m = decode(bytes);
  ASSERT_TRUE(m.ok()) << m.status().message();
  const auto& out = std::get<TrackerFrame>(m.value());
  EXPECT_EQ(out.timestamp_us, in.timestamp_us);
  EXPECT_EQ(out.sequence, 42u);
  EXPECT_EQ(out.valid, kAllParts);
  EXPECT_TRUE(out.head.position.isApprox(in.head.position));
  EXPECT_TRUE(out.head.orientation.isApprox(in.head.orientation));
  EXPECT_TRUE(out.fingertips[9].isApprox(in.fingertips[9]));
  EXPECT_TRUE(out.right_hand[25].position.isApprox(in.right_hand[25].position));
}

TEST(Codec, AbsentPartsAreNotSent) {
  TrackerFrame in = full_frame();
  in.valid = kHead;
  const size_t head_only = encode(in).size();
  EXPECT_LT(head_only, encode(full_frame()).size() / 4);
  Result<Message> m = decode(encode(in));
  ASSERT_TRUE(m.ok());
  EXPECT_EQ(std::get<TrackerFrame>(m.value()).valid, kHead);
}

// The encoder reuses one builder a thread: every count of points, encoded one after another
// (a session's answers), must come back as it went.
TEST(Codec, PoseFramesOfEveryPointCountRoundTripBackToBack) {
  SessionList opened;  // what a session's thread encodes first
  opened.sessions.push_back({"replay-0-786068", "n", kHead, 0, 1.6f, false});
  ASSERT_TRUE(decode(encode(opened)).ok());
  // Fields at their defaults are left out of the buffer: both parities of the layout.
  for (int n = 0; n <= 2 * kNumKeypoints + 1; ++n) {
    PoseFrame p;
    p.session = "replay-0-786068";
    p.sequence = static_cast<uint32_t>(n % 2);
    p.joints.assign(kNumKeypoints, Eigen::Vector3f(0, 1, 0));
    p.timings.steps = static_cast<uint32_t>(n);
    p.body_height_m = 1.6f;
    p.display_time_us = 5;
    const int count = n / 2;
    for (int i = 0; i < count; ++i) p.targets.push_back(Eigen::Vector3f(0.01f * i, 1.5f, 0.2f));
    Result<Message> m = decode(encode(p));
    ASSERT_TRUE(m.ok()) << count << " targets: " << m.status().message();
    const auto& q = std::get<PoseFrame>(m.value());
    ASSERT_EQ(q.targets.size(), static_cast<size_t>(count));
    if (count > 0) {
      EXPECT_TRUE(q.targets.back().isApprox(p.targets.back()));
    }
    EXPECT_EQ(q.joints.size(), 65u);
  }
}

TEST(Codec, PoseFrameAndTheOtherMessagesRoundTrip) {
  PoseFrame p;
  p.session = "s-1";
  p.timestamp_us = 7;
  p.translation = {1, 2, 3};
  p.body_pose[20] = {0.1f, 0.2f, 0.3f};
  p.right_hand_pose[14] = {0.5f, 0, 0};
  p.joints.assign(kNumKeypoints, Eigen::Vector3f(0, 1, 0));
  p.timings.solve_us = 35000;
  p.timings.steps = 2;
  p.body_height_m = 1.72f;
  Result<Message> m = decode(encode(p));
  ASSERT_TRUE(m.ok()) << m.status().message();
  const auto& q = std::get<PoseFrame>(m.value());
  EXPECT_EQ(q.session, "s-1");
  EXPECT_TRUE(q.body_pose[20].isApprox(p.body_pose[20]));
  EXPECT_TRUE(q.right_hand_pose[14].isApprox(p.right_hand_pose[14]));
  EXPECT_EQ(q.joints.size(), 65u);
  EXPECT_EQ(q.timings.steps, 2u);
  EXPECT_FLOAT_EQ(q.body_height_m, 1.72f);

  SessionOpen open{"quest", "secret", 1.8f, kHead | kLeftWrist, "me"};
  const auto o = std::get<SessionOpen>(decode(encode(open)).value());
  EXPECT_EQ(o.client_name, "quest");
  EXPECT_EQ(o.token, "secret");
  EXPECT_FLOAT_EQ(o.body_height_m, 1.8f);
  EXPECT_EQ(o.session, "me");

  const auto e =
      std::get<ErrorMessage>(decode(encode(ErrorMessage{WireError::kOverloaded, "x"})).value());
  EXPECT_EQ(e.code, WireError::kOverloaded);
  const auto s = std::get<Subscribe>(decode(encode(Subscribe{{"a", "b"}})).value());
  EXPECT_EQ(s.sessions, (std::vector<std::string>{"a", "b"}));
  SessionList list;
  list.sessions.push_back({"a", "n", kHead, 5, 1.64f, true});
  const SessionInfo info = std::get<SessionList>(decode(encode(list)).value()).sessions[0];
  EXPECT_EQ(info.frames, 5u);
  EXPECT_FLOAT_EQ(info.body_height_m, 1.64f);
  EXPECT_TRUE(info.height_estimated);
  EXPECT_EQ(std::get<Close>(decode(encode(Close{"bye"})).value()).reason, "bye");
  EXPECT_FALSE(std::get<Close>(decode(encode(Close{"bye"})).value()).reconnect);
  EXPECT_TRUE(std::get<Close>(decode(encode(Close{"draining", true})).value()).reconnect);
}

void expect_error(const std::vector<uint8_t>& bytes, const std::string& fragment) {
  Result<Message> m = decode(bytes);
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.status().message().find(fragment), std::string::npos) << m.status().message();
}

TEST(Codec, RejectsWhatIsNotAFusionMessage) {
  expect_error({}, "not a fusion message");
  expect_error(std::vector<uint8_t>(100, 0xab), "not a fusion message");
  std::vector<uint8_t> big = encode(full_frame());
  big.resize(70 * 1024);
  expect_error(big, "at most");
}

TEST(Codec, EveryTruncationIsAnErrorNotACrash) {
  const std::vector<uint8_t> bytes = encode(full_frame());
  for (size_t n = 0; n < bytes.size(); ++n) {
    std::vector<uint8_t> prefix(bytes.begin(), bytes.begin() + static_cast<long>(n));
    EXPECT_FALSE(decode(prefix).ok()) << n;
  }
}

TEST(Codec, EveryFlippedByteIsHandled) {
  const std::vector<uint8_t> bytes = encode(full_frame());
  int rejected = 0;
  for (size_t i = 0; i < bytes.size(); ++i) {
    std::vector<uint8_t> b = bytes;
    b[i] ^= 0x5a;
    rejected += decode(b).ok() ? 0 : 1;  // either outcome is fine; no crash, no sanitizer report
  }
  EXPECT_GT(rejected, 0);
}

// Buffers a correct client would never send, built with the generated API.
std::vector<uint8_t> raw_frame(int tips, float quat_w, w::Parts valid, float x = 0) {
  flatbuffers::FlatBufferBuilder b;
  std::vector<w::Vec3> v(static_cast<size_t>(tips), w::Vec3(x, 1, 0));
  const auto tips_offset = b.CreateVectorOfStructs(v);
  const w::Pose3 head(w::Vec3(x, 1.6f, 0), w::Quat(0, 0, 0, quat_w));
  w::TrackerFrameBuilder t(b);
  t.add_valid(valid);
  t.add_head(&head);
  t.add_fingertips(tips_offset);
  const auto frame = t.Finish();
  w::FinishEnvelopeBuffer(b, w::CreateEnvelope(b, w::Message::TrackerFrame, frame.Union()));
  return {b.GetBufferPointer(), b.GetBufferPointer() + b.GetSize()};
}

TEST(Codec, NamesTheFieldThatIsWrong) {
  expect_error(raw_frame(9, 1, w::Parts::Head | w::Parts::LeftFingertips),
               "TrackerFrame.fingertips: 9 entries, expected 10");
  expect_error(raw_frame(10, 0.5f, w::Parts::Head),
               "TrackerFrame.head: orientation is not a unit quaternion");
  expect_error(raw_frame(10, 1, w::Parts::Head, std::nanf("")),
               "TrackerFrame.head: not a finite number");
  expect_error(raw_frame(10, 1, static_cast<w::Parts>(1u << 20)),
               "TrackerFrame.valid: unknown part flags");
  expect_error(raw_frame(10, 1, w::Parts::LeftHandJoints), "TrackerFrame.left_hand: missing");
  EXPECT_TRUE(decode(raw_frame(10, 1, w::Parts::Head | w::Parts::LeftFingertips)).ok());
}

TEST(Codec, RefusesFramesThatAreNotABody) {
  TrackerFrame far = full_frame();
  far.head.position = {1e30f, 1.6f, 0};
  expect_error(encode(far), "TrackerFrame.head: position (1e+30, 1.6, 0) is 1e+30 m from the");
  TrackerFrame tip = full_frame();
  tip.fingertips[7] = tip.right_wrist.position + Eigen::Vector3f(0, 0.5f, 0);
  expect_error(encode(tip), "TrackerFrame.fingertips[7]: position");
  TrackerFrame joint = full_frame();
  joint.valid = kHead | kLeftHandJoints;  // the hand's own wrist joint is the reference
  joint.left_hand[9].position += Eigen::Vector3f(0.4f, 0, 0);
  expect_error(encode(joint), "TrackerFrame.left_hand[9]: position");
  TrackerFrame reach = full_frame();
  reach.left_wrist.position = reach.head.position + Eigen::Vector3f(2, 0, 0);
  reach.valid = kHead | kLeftWrist;
  expect_error(encode(reach), "TrackerFrame.left_wrist: position");
  // A display time before the frame, or further ahead than a headset predicts.
  TrackerFrame early = full_frame();
  early.timestamp_us = 1'000'000;
  early.predicted_display_time_us = 999'000;
  expect_error(encode(early), "TrackerFrame.predicted_display_time_us: 999000 is not in");
  early.predicted_display_time_us = 1'300'000;
  expect_error(encode(early), "TrackerFrame.predicted_display_time_us: 1300000 is not in");
  early.predicted_display_time_us = 1'020'000;
  const Result<Message> ahead = decode(encode(early));
  ASSERT_TRUE(ahead.ok()) << ahead.status().message();
  EXPECT_EQ(std::get<TrackerFrame>(ahead.value()).predicted_display_time_us, 1'020'000u);
  // The limits are the codec's to set.
  Limits room;
  room.room_radius_m = 1;
  EXPECT_FALSE(decode(encode(full_frame()), room).ok());
  EXPECT_TRUE(decode(encode(full_frame())).ok());
}

TEST(Codec, RefusesAnEmptyEnvelopeAndBadSessionOpen) {
  flatbuffers::FlatBufferBuilder b;
  w::FinishEnvelopeBuffer(b, w::CreateEnvelope(b));
  expect_error({b.GetBufferPointer(), b.GetBufferPointer() + b.GetSize()},
               "Envelope.message: empty");
  expect_error(encode(SessionOpen{"x", "", 7.0f, 0, ""}), "SessionOpen.body_height_m");
  expect_error(encode(SessionOpen{std::string(300, 'x'), "", 0, 0, ""}), "SessionOpen.client_name");
}

TEST(PoseFrame, JointAxisAnglesRoundTripInSmplxOrder) {
  std::array<Eigen::Vector3f, kNumSmplxJoints> aa;
  for (int j = 0; j < kNumSmplxJoints; ++j) aa[j] = Eigen::Vector3f(0.01f * j, -0.02f * j, 0.5f);
  PoseFrame p;
  set_joint_axis_angles(aa, &p);
  EXPECT_TRUE(p.body_pose[0].isApprox(aa[1]));
  EXPECT_TRUE(p.jaw_pose.isApprox(aa[22]));
  EXPECT_TRUE(p.left_hand_pose[0].isApprox(aa[25]));
  EXPECT_TRUE(p.right_hand_pose[14].isApprox(aa[54]));
  const auto back = joint_axis_angles(p);
  for (int j = 0; j < kNumSmplxJoints; ++j) EXPECT_TRUE(back[j].isApprox(aa[j])) << j;
}

TEST(Codec, ActionRoundTripsAndItsFieldsAreChecked) {
  const auto m = decode(encode(Action{"clap_twice", 0.5f}));
  ASSERT_TRUE(m.ok()) << m.status().message();
  EXPECT_EQ(std::get<Action>(m.value()).name, "clap_twice");
  EXPECT_FLOAT_EQ(std::get<Action>(m.value()).delay_s, 0.5f);
  EXPECT_STREQ(message_name(m.value()), "Action");
  expect_error(encode(Action{"", 0}), "Action.name: empty");
  expect_error(encode(Action{"x", -1}), "Action.delay_s");
  expect_error(encode(Action{"x", 60}), "Action.delay_s");
}

// Found by tests/fuzz (fuzz_codec): a union type with no table behind it passes the verifier.
TEST(Codec, RefusesAUnionTypeWithoutItsTable) {
  for (w::Message type :
       {w::Message::SessionOpen, w::Message::TrackerFrame, w::Message::PoseFrame, w::Message::Error,
        w::Message::Close, w::Message::Subscribe, w::Message::SessionList}) {
    flatbuffers::FlatBufferBuilder b;
    w::FinishEnvelopeBuffer(b, w::CreateEnvelope(b, type));
    expect_error({b.GetBufferPointer(), b.GetBufferPointer() + b.GetSize()},
                 "Envelope.message: missing (the type says");
  }
}

TEST(Recording, RoundTripsAndReportsTheOffsetOfABadRecord) {
  testing::ScopedTempDir dir;
  const std::string path = dir.path().string() + "/a.fsnrec";
  {
    Result<RecordWriter> w = RecordWriter::open(path);
    ASSERT_TRUE(w.ok());
    ASSERT_TRUE(w.value().write(10, full_frame()).ok());
    ASSERT_TRUE(w.value().write(20, Close{"end"}).ok());
  }
  Result<std::vector<Record>> r = read_recording(path);
  ASSERT_TRUE(r.ok()) << r.status().message();
  ASSERT_EQ(r.value().size(), 2u);
  EXPECT_EQ(r.value()[1].time_us, 20u);
  EXPECT_TRUE(std::holds_alternative<TrackerFrame>(r.value()[0].message));

  std::filesystem::resize_file(path, std::filesystem::file_size(path) - 3);
  r = read_recording(path);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("at byte"), std::string::npos) << r.status().message();

  std::ofstream(dir.path() / "b.fsnrec") << "hello";
  r = read_recording((dir.path() / "b.fsnrec").string());
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("not a fusion recording"), std::string::npos);
}

TEST(Topics, HaveOneLength) {
  EXPECT_EQ(pose_topic("s1").size(), kTopicBytes);
  EXPECT_NE(pose_topic("s1"), pose_topic("s10").substr(0, kTopicBytes));
  EXPECT_NE(pose_topic("s10").rfind(pose_topic("s1"), 0), 0u);  // no prefix match
}

}  // namespace
}  // namespace fusion::protocol
