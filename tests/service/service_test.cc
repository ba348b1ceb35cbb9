// The service end to end on loopback: real sockets, the real default model, the client library.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>
#include <zmq.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <thread>
#include <zmq.hpp>

#include "body/kinematics.h"
#include "core/strings.h"
#include "protocol/codec.h"
#include "protocol/record.h"
#include "service/client/client.h"
#include "service/params.h"
#include "service/server.h"
#include "stream/observation.h"
#include "support/temp_dir.h"
#include "support/test_smplx.h"

namespace fusion::service {
namespace {

int free_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t len = sizeof a;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  ::close(fd);
  return ntohs(a.sin_port);
}

// A TCP connection to loopback `port` with a 2 s receive timeout, or -1.
int connect_loopback(int port) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  timeval tv{2, 0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  return fd;
}

// A raw HTTP/1.1 GET on loopback: the whole response.
std::string http_get(int port, const std::string& path) {
  const int fd = connect_loopback(port);
  if (fd < 0) return "";
  const std::string request =
      cat("GET ", path, " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n");
  (void)::send(fd, request.data(), request.size(), 0);
  std::string response;
  char buf[4096];
  for (ssize_t n; (n = ::recv(fd, buf, sizeof buf, 0)) > 0;)
    response.append(buf, static_cast<size_t>(n));
  ::close(fd);
  return response;
}

const stream::StreamModel& default_model() {
  static const std::unique_ptr<stream::StreamModel> model = [] {
    ServeParams p;
    p.model = FUSION_SOURCE_DIR "/models/fusion-stream.pt";
    auto m = load_model(p);
    EXPECT_TRUE(m.ok()) << m.status().message();
    return std::move(m).value();
  }();
  return *model;
}

ServeParams loopback_params() {
  ServeParams p;
  p.zmq_in = cat("tcp://127.0.0.1:", free_port());
  p.zmq_out = cat("tcp://127.0.0.1:", free_port());
  p.http = cat("127.0.0.1:", free_port());
  p.idle_timeout_s = 30;
  return p;
}

protocol::TrackerFrame frame_at(int i) {
  const auto model = body::BodyModel::default_body();
  body::Pose pose = body::Pose::rest();
  pose.translation.y() = model->pelvis_height_m();
  pose.axis_angle[body::kLeftShoulder] = Eigen::Vector3f(0, 0, -0.02f * (i % 50));
  body::FkFrame fk;
  body::forward_kinematics(*model, pose, &fk);
  const uint32_t parts = stream::kPartHead | stream::kPartLeftWrist | stream::kPartRightWrist |
                         stream::kPartLeftFingertips | stream::kPartRightFingertips;
  const stream::TrackerInput in = stream::tracker_input(*model, fk, parts, i * 11'111);
  protocol::TrackerFrame f;
  f.timestamp_us = static_cast<uint64_t>(in.time_us);
  f.sequence = static_cast<uint32_t>(i);
  f.valid = in.parts;
  f.head = {in.view_position, in.view_orientation};
  f.left_wrist = {in.wrist_position[0], in.wrist_orientation[0]};
  f.right_wrist = {in.wrist_position[1], in.wrist_orientation[1]};
  f.fingertips = in.fingertips;
  return f;
}

// Sends `count` frames at 90 Hz from `first` (with only the `parts` given, when not 0); the poses
// that answer them.
int stream_frames(client::Client& c, int first, int count, uint32_t parts = 0) {
  int poses = 0;
  for (int i = first; i < first + count; ++i) {
    protocol::TrackerFrame f = frame_at(i);
    if (parts != 0) f.valid = parts;
    EXPECT_TRUE(c.send(f).ok());
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(11);
    while (std::chrono::steady_clock::now() < deadline)
      if (auto m = c.receive(2); m && std::holds_alternative<protocol::PoseFrame>(*m)) ++poses;
  }
  // The stragglers: until every pose is in or none has come for a second (a slow build, such as
  // a sanitizer's, answers later, never not at all).
  auto heard = std::chrono::steady_clock::now();
  while (poses < count && std::chrono::steady_clock::now() - heard < std::chrono::seconds(1))
    if (auto m = c.receive(20); m && std::holds_alternative<protocol::PoseFrame>(*m)) {
      ++poses;
      heard = std::chrono::steady_clock::now();
    }
  return poses;
}

client::ClientOptions options(const ServeParams& p, bool ws, const std::string& session) {
  client::ClientOptions o;
  o.endpoint = ws ? cat("ws://", p.http) : p.zmq_in;
  o.session = session;
  o.client_name = "service_test";
  o.open_timeout_ms = 3000;
  o.reconnect_ms = 100;
  return o;
}

TEST(Service, ZeroMqClientGetsEveryPoseAndSubscribersSeeThem) {
  const ServeParams p = loopback_params();
  Server server(default_model(), p);
  ASSERT_TRUE(server.start().ok());
  auto zmq_sub = client::Subscriber::connect(p.zmq_out, {"alice"});
  auto ws_sub = client::Subscriber::connect(cat("ws://", p.http), {});
  ASSERT_TRUE(zmq_sub.ok() && ws_sub.ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(200));  // SUB joins late otherwise
  auto c = client::Client::connect(options(p, false, "alice"));
  ASSERT_TRUE(c.ok()) << c.status().message();
  EXPECT_EQ(c.value()->session(), "alice");
  EXPECT_EQ(stream_frames(*c.value(), 0, 60), 60);
  int seen = 0, seen_ws = 0;
  while (zmq_sub.value()->receive(100)) ++seen;
  while (ws_sub.value()->receive(100)) ++seen_ws;
  EXPECT_GE(seen, 55);
  EXPECT_GE(seen_ws, 1);  // a watcher gets the newest pose of each session, maybe not all
  EXPECT_EQ(server.metrics().frames_in.load(), 60u);
  // The optimiser ticks on its own thread; on a loaded machine give it time.
  for (int i = 0; i < 100 && server.metrics().ticks.load() == 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  EXPECT_GT(server.metrics().ticks.load(), 0u);
  const auto pose = zmq_sub.value()->receive(10);  // drained
  EXPECT_FALSE(pose.has_value());
  // No height at SessionOpen: the session's is estimated, and /metrics says so.
  const std::string metrics = http_get(server.http_port(), "/metrics");
  EXPECT_NE(
      metrics.find("fusion_session_body_height_meters{session=\"alice\",estimated=\"true\"} 1."),
      std::string::npos)
      << metrics;
}

TEST(Service, WebSocketClientGetsPosesWithTheSMPLXBody) {
  const ServeParams p = loopback_params();
  Server server(default_model(), p);
  ASSERT_TRUE(server.start().ok());
  auto c = client::Client::connect(options(p, true, ""));
  ASSERT_TRUE(c.ok()) << c.status().message();
  // No id given: one of the client's own, which also went in the URL (for a balancer's hash).
  EXPECT_EQ(c.value()->session().rfind("c-", 0), 0u);
  EXPECT_EQ(c.value()->session().size(), 18u);
  EXPECT_EQ(server.sessions().list().sessions.at(0).session, c.value()->session());
  ASSERT_TRUE(c.value()->send(frame_at(0)).ok());
  std::optional<protocol::Message> m = c.value()->receive(2000);
  ASSERT_TRUE(m.has_value());
  const auto& pose = std::get<protocol::PoseFrame>(*m);
  EXPECT_EQ(pose.joints.size(), 65u);
  EXPECT_EQ(pose.targets.size(), 13u);
  EXPECT_EQ(pose.session, c.value()->session());
  EXPECT_GT(pose.body_height_m, 1.0f);  // the body's height, estimated from the head
  // The head joint where the headset put it (within the correction's vertical limit).
  const auto truth = frame_at(0);
  EXPECT_LT((pose.joints[body::kHead] - pose.targets[0]).norm(), 0.01f);
  (void)truth;
}

TEST(Service, RefusesAWrongTokenAndAFullService) {
  ServeParams p = loopback_params();
  p.token = "s3cret";
  p.max_sessions = 1;
  Server server(default_model(), p);
  ASSERT_TRUE(server.start().ok());
  client::ClientOptions o = options(p, false, "a");
  o.token = "nope";
  auto refused = client::Client::connect(o);
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("wrong token"), std::string::npos)
      << refused.status().message();
  o.token = "s3cret";
  auto first = client::Client::connect(o);
  ASSERT_TRUE(first.ok()) << first.status().message();
  o.session = "b";
  auto second = client::Client::connect(o);
  ASSERT_FALSE(second.ok());
  EXPECT_NE(second.status().message().find("full"), std::string::npos) << second.status().message();
  EXPECT_EQ(server.metrics().rejected.load(), 2u);
}

TEST(Service, ABadMessageGetsAnErrorAndTheSessionGoesOn) {
  const ServeParams p = loopback_params();
  Server server(default_model(), p);
  ASSERT_TRUE(server.start().ok());
  auto c = client::Client::connect(options(p, false, "bob"));
  ASSERT_TRUE(c.ok());
  zmq::context_t ctx;
  zmq::socket_t raw(ctx, zmq::socket_type::dealer);
  raw.set(zmq::sockopt::routing_id, "bob");  // the same session, a second socket
  raw.set(zmq::sockopt::linger, 0);
  raw.connect(p.zmq_in);
  const std::string junk = "definitely not a flatbuffer";
  raw.send(zmq::buffer(junk));
  zmq::message_t reply;
  raw.set(zmq::sockopt::rcvtimeo, 2000);
  ASSERT_TRUE(raw.recv(reply));
  auto m = protocol::decode({static_cast<const uint8_t*>(reply.data()), reply.size()});
  ASSERT_TRUE(m.ok());
  const auto& e = std::get<protocol::ErrorMessage>(m.value());
  EXPECT_EQ(e.code, protocol::WireError::kBadMessage);
  EXPECT_NE(e.text.find("not a fusion message"), std::string::npos) << e.text;
  // A frame before SessionOpen on a session that does not exist.
  zmq::socket_t stranger(ctx, zmq::socket_type::dealer);
  stranger.set(zmq::sockopt::routing_id, "nobody");
  stranger.set(zmq::sockopt::linger, 0);
  stranger.set(zmq::sockopt::rcvtimeo, 2000);
  stranger.connect(p.zmq_in);
  stranger.send(zmq::buffer(protocol::encode(frame_at(0))));
  ASSERT_TRUE(stranger.recv(reply));
  m = protocol::decode({static_cast<const uint8_t*>(reply.data()), reply.size()});
  EXPECT_EQ(std::get<protocol::ErrorMessage>(m.value()).code, protocol::WireError::kNoSession);
  EXPECT_EQ(server.metrics().bad_messages.load(), 1u);
  raw.close();  // the handover gave "bob" to raw; "bob"'s client reconnects on its next send
  auto c2 = client::Client::connect(options(p, false, "bob"));
  ASSERT_TRUE(c2.ok());
  EXPECT_GT(stream_frames(*c2.value(), 0, 10), 8);
}

// One request on a raw DEALER of an open session, its answer.
protocol::Message ask(zmq::socket_t& s, const std::vector<uint8_t>& bytes) {
  s.send(zmq::buffer(bytes));
  zmq::message_t reply;
  EXPECT_TRUE(s.recv(reply));
  auto m = protocol::decode({static_cast<const uint8_t*>(reply.data()), reply.size()});
  EXPECT_TRUE(m.ok()) << m.status().message();
  return m.ok() ? std::move(m).value() : protocol::Message(protocol::Close{});
}

// A raw DEALER with routing id `id` on `endpoint`, its session opened (asserted by the caller
// through `opened`).
zmq::socket_t open_dealer(zmq::context_t& ctx, const std::string& endpoint, const std::string& id,
                          bool* opened) {
  zmq::socket_t s(ctx, zmq::socket_type::dealer);
  s.set(zmq::sockopt::routing_id, id);
  s.set(zmq::sockopt::linger, 0);
  s.set(zmq::sockopt::rcvtimeo, 3000);
  s.connect(endpoint);
  *opened = std::holds_alternative<protocol::SessionList>(
      ask(s, protocol::encode(protocol::SessionOpen{id, "", 0, 0, ""})));
  return s;
}

std::string error_text(const protocol::Message& m) {
  const auto* e = std::get_if<protocol::ErrorMessage>(&m);
  return e == nullptr ? "(not an error)" : e->text;
}

TEST(Service, EveryBadInputGetsAnErrorOnTheSameConnectionAndServingGoesOn) {
  ServeParams p = loopback_params();
  p.max_sessions = 2;
  Server server(default_model(), p);
  ASSERT_TRUE(server.start().ok());
  auto bystander = client::Client::connect(options(p, false, "bystander"));
  ASSERT_TRUE(bystander.ok());
  zmq::context_t ctx;
  bool opened = false;
  zmq::socket_t s = open_dealer(ctx, p.zmq_in, "dave", &opened);
  ASSERT_TRUE(opened);
  // Random bytes; a wrong identifier; a truncated buffer; an oversized message.
  std::vector<uint8_t> random(200);
  for (size_t i = 0; i < random.size(); ++i) random[i] = static_cast<uint8_t>(i * 7919 + 13);
  EXPECT_NE(error_text(ask(s, random)).find("not a fusion message"), std::string::npos);
  std::vector<uint8_t> frame = protocol::encode(frame_at(1));
  std::vector<uint8_t> wrong_id = frame;
  wrong_id[4] = 'X';
  EXPECT_NE(error_text(ask(s, wrong_id)).find("FSN1"), std::string::npos);
  std::vector<uint8_t> truncated(frame.begin(),
                                 frame.begin() + static_cast<long>(frame.size() / 2));
  EXPECT_NE(error_text(ask(s, truncated)).find("verifier"), std::string::npos);
  std::vector<uint8_t> huge = frame;
  huge.resize(100 * 1024);
  EXPECT_NE(error_text(ask(s, huge)).find("at most"), std::string::npos);
  // NaN coordinates.
  protocol::TrackerFrame nan = frame_at(2);
  nan.head.position.x() = std::nanf("");
  EXPECT_NE(error_text(ask(s, protocol::encode(nan))).find("TrackerFrame.head"), std::string::npos);
  // A good frame, then one whose timestamp goes backwards.
  EXPECT_TRUE(std::holds_alternative<protocol::PoseFrame>(ask(s, protocol::encode(frame_at(10)))));
  EXPECT_NE(error_text(ask(s, protocol::encode(frame_at(5)))).find("not after"), std::string::npos);
  // A session flood past the limit (2: bystander and dave).
  zmq::socket_t extra(ctx, zmq::socket_type::dealer);
  extra.set(zmq::sockopt::routing_id, "eve");
  extra.set(zmq::sockopt::linger, 0);
  extra.set(zmq::sockopt::rcvtimeo, 3000);
  extra.connect(p.zmq_in);
  EXPECT_NE(error_text(ask(extra, protocol::encode(protocol::SessionOpen{"eve", "", 0, 0, ""})))
                .find("full"),
            std::string::npos);
  // dave's session and everyone else's go on.
  EXPECT_TRUE(std::holds_alternative<protocol::PoseFrame>(ask(s, protocol::encode(frame_at(11)))));
  EXPECT_EQ(stream_frames(*bystander.value(), 0, 10), 10);
  EXPECT_EQ(server.metrics().dropped_stale.load(), 1u);
}

TEST(Service, ServesMetricsAndViewerFilesButNothingOutsideTheRoot) {
  testing::ScopedTempDir dir;
  std::filesystem::create_directories(dir.path() / "www");
  std::ofstream(dir.path() / "www" / "index.html") << "<html>viewer</html>";
  std::ofstream(dir.path() / "secret.txt") << "TOP-SECRET";
  ServeParams p = loopback_params();
  p.web_root = (dir.path() / "www").string();
  Server server(default_model(), p);
  ASSERT_TRUE(server.start().ok());
  const std::string metrics = http_get(server.http_port(), "/metrics");
  EXPECT_NE(metrics.find("200 OK"), std::string::npos) << metrics;
  EXPECT_NE(metrics.find("fusion_frame_latency_seconds_bucket"), std::string::npos);
  EXPECT_NE(metrics.find("fusion_sessions 0"), std::string::npos);
  // No SMPL-X body: no mesh (the viewer draws capsules).
  EXPECT_NE(http_get(server.http_port(), "/body").find("404"), std::string::npos);
  EXPECT_NE(http_get(server.http_port(), "/").find("viewer"), std::string::npos);
  for (const char* path :
       {"/../secret.txt", "/%2e%2e/secret.txt", "/..%2fsecret.txt", "/www/../../secret.txt"})
    EXPECT_EQ(http_get(server.http_port(), path).find("TOP-SECRET"), std::string::npos) << path;
}

TEST(Service, AnswersOnTheUsersSmplxBodyAndServesItsMesh) {
  testing::ScopedTempDir dir;
  const std::string file = (dir.path() / "smplx.npz").string();
  ASSERT_TRUE(fusion::testing::make_test_smplx().write(file).ok());
  ServeParams p = loopback_params();
  p.model = FUSION_SOURCE_DIR "/models/fusion-stream.pt";
  p.smplx = file;
  // The test model's vertex i sits on joint i: its distal finger joints stand for the tips.
  p.fingertip_vertices = {39, 27, 30, 36, 33, 54, 42, 45, 51, 48};
  p.betas = {0.5f, -0.3f};
  auto model = load_model(p);
  ASSERT_TRUE(model.ok()) << model.status().message();
  EXPECT_TRUE(model.value()->own_body());
  Server server(*model.value(), p);
  ASSERT_TRUE(server.start().ok());
  const std::string body = http_get(server.http_port(), "/body");
  ASSERT_NE(body.find("200 OK"), std::string::npos) << body.substr(0, 200);
  const nlohmann::json mesh = nlohmann::json::parse(body.substr(body.find("\r\n\r\n") + 4));
  EXPECT_EQ(mesh["vertices"].size(), 3u * (55 + 40));
  EXPECT_EQ(mesh["skin_index"].size(), 4u * (55 + 40));
  EXPECT_EQ(mesh["parents"].size(), 55u);
  EXPECT_EQ(mesh["parents"][0], -1);
  // Answers are on that body: at its height, told and not estimated, the head on the tracker.
  auto c = client::Client::connect(options(p, true, ""));
  ASSERT_TRUE(c.ok()) << c.status().message();
  ASSERT_TRUE(c.value()->send(frame_at(0)).ok());
  const std::optional<protocol::Message> m = c.value()->receive(3000);
  ASSERT_TRUE(m.has_value());
  const auto& pose = std::get<protocol::PoseFrame>(*m);
  EXPECT_FLOAT_EQ(pose.body_height_m, model.value()->answer_body().height_m());
  EXPECT_LT((pose.joints[body::kHead] - pose.targets[0]).norm(), 0.01f);
  // Betas for a file without them, or a wrong number of fingertips, are refused by name.
  ServeParams bad = p;
  bad.betas.assign(30, 0.1f);
  EXPECT_NE(load_model(bad).status().message().find("betas: 30 given"), std::string::npos);
  bad = p;
  bad.fingertip_vertices = {1, 2};
  EXPECT_NE(validate(bad).message().find("fingertip_vertices: 2 given"), std::string::npos);
}

// The status line of a raw WebSocket upgrade with the given Origin header.
std::string upgrade_status(int port, const std::string& origin) {
  const int fd = connect_loopback(port);
  if (fd < 0) return "";
  const std::string request =
      cat("GET / HTTP/1.1\r\nHost: 127.0.0.1:", port,
          "\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Version: 13\r\n"
          "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Protocol: fusion.v1\r\n",
          origin.empty() ? "" : cat("Origin: ", origin, "\r\n"), "\r\n");
  (void)::send(fd, request.data(), request.size(), 0);
  char buf[512];
  const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
  ::close(fd);
  const std::string response = n > 0 ? std::string(buf, static_cast<size_t>(n)) : "";
  return response.substr(0, response.find("\r\n"));
}

TEST(Service, WebSocketsFromOtherOriginsAreRefusedUnlessAllowed) {
  ServeParams p = loopback_params();
  p.origins = {"https://app.example"};
  Server server(default_model(), p);
  ASSERT_TRUE(server.start().ok());
  const int port = server.http_port();
  EXPECT_NE(upgrade_status(port, "").find("101"), std::string::npos);  // not a browser
  EXPECT_NE(upgrade_status(port, cat("http://127.0.0.1:", port)).find("101"), std::string::npos);
  EXPECT_NE(upgrade_status(port, "https://app.example").find("101"), std::string::npos);
  // A page elsewhere must not drive a user's avatar through their browser.
  EXPECT_EQ(upgrade_status(port, "https://evil.example").find("101"), std::string::npos);
  EXPECT_EQ(upgrade_status(port, "https://app.example.evil.example").find("101"),
            std::string::npos);
}

TEST(Service, ClientsCarryOnWhenTheServiceRestarts) {
  const ServeParams p = loopback_params();
  auto server = std::make_unique<Server>(default_model(), p);
  ASSERT_TRUE(server->start().ok());
  auto c = client::Client::connect(options(p, false, "carol"));
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(stream_frames(*c.value(), 0, 10), 10);
  server.reset();  // the service goes away
  server = std::make_unique<Server>(default_model(), p);
  ASSERT_TRUE(server->start().ok());
  int poses = 0;
  for (int round = 0; round < 10 && poses < 5; ++round)
    poses += stream_frames(*c.value(), 10 + 10 * round, 10);
  EXPECT_GE(poses, 5);
  EXPECT_GE(c.value()->reopened(), 1);
}

// The status line and body of an HTTP GET.
std::pair<int, std::string> http_status(int port, const std::string& path) {
  const std::string r = http_get(port, path);
  const auto sp = r.find(' ');
  const auto body = r.find("\r\n\r\n");
  if (sp == std::string::npos || body == std::string::npos) return {0, r};
  return {std::atoi(r.c_str() + sp + 1), r.substr(body + 4)};
}

// The request line a WebSocket client sends to `endpoint_path` (a listener of this test's,
// which answers nothing).
std::string upgrade_request_line(const std::string& path, const std::string& session) {
  const int listener = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ::bind(listener, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t len = sizeof a;
  ::getsockname(listener, reinterpret_cast<sockaddr*>(&a), &len);
  ::listen(listener, 1);
  client::ClientOptions o;
  o.endpoint = cat("ws://127.0.0.1:", ntohs(a.sin_port), path);
  o.session = session;
  o.open_timeout_ms = 500;
  std::thread connecting([&] { (void)client::Client::connect(o); });
  const int fd = ::accept(listener, nullptr, nullptr);
  timeval tv{2, 0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  std::string head;
  char buf[1024];
  for (ssize_t n;
       head.find("\r\n") == std::string::npos && (n = ::recv(fd, buf, sizeof buf, 0)) > 0;)
    head.append(buf, static_cast<size_t>(n));
  connecting.join();
  ::close(fd);
  ::close(listener);
  return head.substr(0, head.find("\r\n"));
}

TEST(Client, TheWebSocketUrlCarriesTheSessionIdForABalancersHash) {
  EXPECT_EQ(upgrade_request_line("", "zed"), "GET /?session=zed HTTP/1.1");
  EXPECT_EQ(upgrade_request_line("/fusion?x=1", "zed"), "GET /fusion?x=1&session=zed HTTP/1.1");
}

TEST(Service, ReadinessSaysWhenTheServiceIsFullAndLivenessAnswers) {
  ServeParams p = loopback_params();
  p.max_sessions = 2;
  Server server(default_model(), p);
  ASSERT_TRUE(server.start().ok());
  const int port = server.http_port();
  EXPECT_EQ(http_status(port, "/ready"),
            std::make_pair(200, std::string("ready: 0 of 2 sessions\n")));
  auto a = client::Client::connect(options(p, false, "ann"));
  auto b = client::Client::connect(options(p, true, "bob"));
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(http_status(port, "/ready"),
            std::make_pair(503, std::string("full: 2 of 2 sessions\n")));
  EXPECT_EQ(http_status(port, "/live"), std::make_pair(200, std::string("live\n")));
  const std::string metrics = http_get(port, "/metrics");
  EXPECT_NE(metrics.find("\nfusion_ready 0\n"), std::string::npos) << metrics;
  EXPECT_NE(metrics.find("\nfusion_draining 0\n"), std::string::npos);
  EXPECT_EQ(server.connections(), 2);  // one ZeroMQ, one WebSocket
}

TEST(Service, ADrainTurnsReadinessOffThenHandsEveryClientOnAndEndsWhenTheyHaveGone) {
  ServeParams p = loopback_params();
  Server server(default_model(), p);
  ASSERT_TRUE(server.start().ok());
  const int port = server.http_port();
  zmq::context_t ctx;
  bool opened = false;
  zmq::socket_t dealer = open_dealer(ctx, p.zmq_in, "dora", &opened);
  ASSERT_TRUE(opened);
  auto ws = client::Client::connect(options(p, true, "wes"));
  ASSERT_TRUE(ws.ok());
  EXPECT_EQ(stream_frames(*ws.value(), 0, 5), 5);

  std::atomic<bool> interrupted{false};
  int left = -1;
  const auto start = std::chrono::steady_clock::now();
  std::thread drainer([&] { left = server.drain(0.5, 20, [&] { return interrupted.load(); }); });
  std::this_thread::sleep_for(std::chrono::milliseconds(150));
  // The notice: not ready, so the balancer sends nothing new, but the sessions are still served.
  EXPECT_EQ(http_status(port, "/ready").first, 503);
  EXPECT_NE(http_status(port, "/ready").second.find("draining"), std::string::npos);
  EXPECT_TRUE(
      std::holds_alternative<protocol::PoseFrame>(ask(dealer, protocol::encode(frame_at(10)))));
  // Then every client is told to reconnect elsewhere, and its session is closed here.
  zmq::message_t told;
  ASSERT_TRUE(dealer.recv(told));
  auto close = protocol::decode({static_cast<const uint8_t*>(told.data()), told.size()});
  ASSERT_TRUE(close.ok() && std::holds_alternative<protocol::Close>(close.value()));
  EXPECT_TRUE(std::get<protocol::Close>(close.value()).reconnect);
  EXPECT_NE(std::get<protocol::Close>(close.value()).reason.find("reconnect"), std::string::npos);
  // The WebSocket client was told too, and the service closed its connection; with nowhere else
  // to go (no balancer here) its retries are refused while the drain lasts.
  for (int i = 0; i < 40 && server.connections() > 1; ++i) (void)ws.value()->receive(50);
  EXPECT_EQ(server.connections(), 1);  // the DEALER's
  bool refused = false;                // once the client has seen its connection go
  for (int i = 0; i < 40 && !refused; ++i) {
    refused = !ws.value()->send(frame_at(20 + i)).ok();
    if (!refused) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  EXPECT_TRUE(refused);
  EXPECT_EQ(server.connections(), 1);
  EXPECT_EQ(server.sessions().size(), 0u);
  // A client that speaks again while draining is told again, not served.
  dealer.send(zmq::buffer(protocol::encode(protocol::SessionOpen{"dora", "", 0, 0, ""})));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_EQ(server.sessions().size(), 0u);
  // The drain ends when the clients have gone, long before its timeout.
  dealer.close();
  ws.value().reset();
  drainer.join();
  EXPECT_EQ(left, 0);
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(10));
}

// An OSC message's address and first string argument, from a bundle element.
struct OscBone {
  std::string address, name;
  std::vector<float> values;
};
std::vector<OscBone> parse_bundle(const std::vector<uint8_t>& b) {
  std::vector<OscBone> out;
  auto str = [&](size_t* at) {
    std::string s(reinterpret_cast<const char*>(&b[*at]));
    *at += (s.size() / 4 + 1) * 4;
    return s;
  };
  auto u32 = [&](size_t at) {
    return (uint32_t{b[at]} << 24) | (uint32_t{b[at + 1]} << 16) | (uint32_t{b[at + 2]} << 8) |
           uint32_t{b[at + 3]};
  };
  size_t at = 0;
  EXPECT_EQ(str(&at), "#bundle");
  at += 8;  // time tag
  while (at + 4 <= b.size()) {
    const size_t size = u32(at), end = at + 4 + size;
    at += 4;
    OscBone m;
    m.address = str(&at);
    const std::string tags = str(&at);
    for (size_t t = 1; t < tags.size(); ++t) {
      if (tags[t] == 's') {
        m.name = str(&at);
      } else {
        const uint32_t v = u32(at);
        float f;
        std::memcpy(&f, &v, sizeof f);
        m.values.push_back(tags[t] == 'f' ? f : static_cast<float>(v));
        at += 4;
      }
    }
    EXPECT_EQ(at, end);
    at = end;
    out.push_back(std::move(m));
  }
  return out;
}

// A raw DEALER that opens session `id`, sends frames [first, first + count) and is then dropped
// without a Close, as a client that crashes or loses its network does.
void vanishing_client(const ServeParams& p, const std::string& id, int first, int count) {
  zmq::context_t ctx;
  zmq::socket_t s(ctx, zmq::socket_type::dealer);
  s.set(zmq::sockopt::routing_id, id);
  s.set(zmq::sockopt::linger, 0);
  s.set(zmq::sockopt::rcvtimeo, 3000);
  s.connect(p.zmq_in);
  protocol::SessionOpen open;
  open.client_name = "vanishing";
  open.inputs = protocol::kAllParts;
  EXPECT_TRUE(std::holds_alternative<protocol::SessionList>(ask(s, protocol::encode(open))));
  for (int i = first; i < first + count; ++i)
    EXPECT_TRUE(std::holds_alternative<protocol::PoseFrame>(ask(s, protocol::encode(frame_at(i)))));
}

uint64_t frames_of(Server& server, const std::string& id) {
  for (const auto& info : server.sessions().list().sessions)
    if (info.session == id) return info.frames;
  return 0;
}

TEST(Service, FaultsOfOneClientLeaveTheOthersServed) {
  ServeParams p = loopback_params();
  p.idle_timeout_s = 1.5;
  Server server(default_model(), p);
  ASSERT_TRUE(server.start().ok());
  // A subscriber that never reads: the PUB's high-water mark drops its poses, nobody waits.
  auto slow = client::Subscriber::connect(p.zmq_out, {});
  ASSERT_TRUE(slow.ok());
  auto steady = client::Client::connect(options(p, false, "steady"));
  ASSERT_TRUE(steady.ok());

  // A client that vanishes mid-stream, then comes back under the same id: its window resumes.
  vanishing_client(p, "flaky", 0, 20);
  EXPECT_EQ(frames_of(server, "flaky"), 20u);
  EXPECT_EQ(stream_frames(*steady.value(), 0, 90), 90);
  vanishing_client(p, "flaky", 20, 10);
  EXPECT_EQ(frames_of(server, "flaky"), 30u);

  // Hand tracking lost for two seconds: head-only frames, every one answered, then hands back.
  EXPECT_EQ(stream_frames(*steady.value(), 90, 180, protocol::kHead), 180);
  EXPECT_EQ(stream_frames(*steady.value(), 270, 60), 60);

  // The vanished client's session is closed after the idle timeout; the steady one is not.
  for (int i = 0; i < 60 && frames_of(server, "flaky") != 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    if (i % 5 == 0) stream_frames(*steady.value(), 330 + i, 1);
  }
  EXPECT_EQ(frames_of(server, "flaky"), 0u);
  EXPECT_GT(frames_of(server, "steady"), 300u);
}

TEST(Service, ASessionActsOutALibraryPlanAndAnUnknownOneIsNamed) {
  ServeParams p = loopback_params();
  p.plans_dir = FUSION_SOURCE_DIR "/models/contact_plans";
  Server server(default_model(), p);
  ASSERT_TRUE(server.start().ok());
  for (bool ws : {false, true}) {
    auto c = client::Client::connect(options(p, ws, ws ? "actor-ws" : "actor"));
    ASSERT_TRUE(c.ok());
    auto next_error = [&] {
      for (int i = 0; i < 50; ++i)
        if (auto m = c.value()->receive(20))
          if (auto* e = std::get_if<protocol::ErrorMessage>(&*m)) return e->text;
      return std::string("(no error)");
    };
    ASSERT_TRUE(c.value()->act("clap_twice").ok());
    EXPECT_NE(next_error().find("send tracker frames before an action"), std::string::npos);
    EXPECT_EQ(stream_frames(*c.value(), 0, 20), 20);
    ASSERT_TRUE(c.value()->act("clpa_twice", 0.5f).ok());
    EXPECT_NE(next_error().find("no action 'clpa_twice' (did you mean clap_twice"),
              std::string::npos);
    ASSERT_TRUE(c.value()->act("clap_twice", 0.2f).ok());
    // Tracking goes on through the action: every frame answered.
    EXPECT_EQ(stream_frames(*c.value(), 20, 90), 90);
  }
}

TEST(Vmc, APoseIsEveryHumanoidBoneInUnityAxesInSmallBundles) {
  const auto model = body::BodyModel::default_body();
  protocol::PoseFrame pose;
  pose.global_orient = Eigen::Vector3f(0, 0.5f, 0);  // turned about Y
  pose.body_pose[body::kLeftElbow - 1] = Eigen::Vector3f(0, 0, 0.3f);
  pose.joints.assign(65, Eigen::Vector3f(0.2f, 0.9f, 0.1f));  // the pelvis at (0.2, 0.9, 0.1)
  std::map<std::string, OscBone> bones;
  int root = 0;
  for (const auto& packet : vmc_packets(pose, *model, 1.5f)) {
    EXPECT_LE(packet.size(), kVmcMaxPacket);
    for (const OscBone& m : parse_bundle(packet)) {
      if (m.address == "/VMC/Ext/Bone/Pos") bones[m.name] = m;
      if (m.address == "/VMC/Ext/Root/Pos") ++root;
      if (m.address == "/VMC/Ext/T") {
        EXPECT_FLOAT_EQ(m.values.at(0), 1.5f);
      }
    }
  }
  EXPECT_EQ(root, 1);
  ASSERT_EQ(bones.size(), 55u);
  for (const char* name : {"Hips", "LeftUpperLeg", "UpperChest", "Head", "LeftHand",
                           "RightThumbDistal", "LeftLittleIntermediate", "RightRingProximal"})
    EXPECT_TRUE(bones.count(name)) << name;
  // Left-handed: x mirrored for positions, (x, -y, -z, w) for rotations.
  const auto& hips = bones["Hips"].values;
  EXPECT_FLOAT_EQ(hips[0], -0.2f);
  EXPECT_FLOAT_EQ(hips[1], 0.9f);
  EXPECT_NEAR(hips[4], -std::sin(0.25f), 1e-6);  // qy of a 0.5 rad turn, negated
  EXPECT_NEAR(hips[6], std::cos(0.25f), 1e-6);
  const auto& elbow = bones["LeftLowerArm"].values;
  EXPECT_NEAR(elbow[5], -std::sin(0.15f), 1e-6);  // qz negated
  // The left upper leg's rest offset points to the body's left: +x in SMPL-X, -x in Unity.
  EXPECT_LT(bones["LeftUpperLeg"].values[0], 0);
}

TEST(Service, DrivesAVmcReceiverAndRecordsEverySession) {
  // A VMC receiver: a UDP socket on loopback.
  const int udp = ::socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(udp, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  socklen_t len = sizeof a;
  ::getsockname(udp, reinterpret_cast<sockaddr*>(&a), &len);
  timeval tv{0, 200'000};
  setsockopt(udp, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  testing::ScopedTempDir dir;

  ServeParams p = loopback_params();
  p.vmc = cat("127.0.0.1:", ntohs(a.sin_port));
  p.vmc_session = "avatar";
  p.record_dir = (dir.path() / "takes").string();
  Server server(default_model(), p);
  ASSERT_TRUE(server.start().ok());
  auto avatar = client::Client::connect(options(p, false, "avatar"));
  auto other = client::Client::connect(options(p, true, "../other"));
  ASSERT_TRUE(avatar.ok() && other.ok());
  EXPECT_EQ(stream_frames(*avatar.value(), 0, 30), 30);
  EXPECT_EQ(stream_frames(*other.value(), 0, 10), 10);

  std::set<std::string> names;
  int bundles = 0;
  std::vector<uint8_t> buf(65536);
  for (ssize_t n; (n = ::recv(udp, buf.data(), buf.size(), 0)) > 0; ++bundles)
    for (const OscBone& m : parse_bundle({buf.begin(), buf.begin() + n})) names.insert(m.name);
  ::close(udp);
  EXPECT_GE(bundles, 30);
  EXPECT_TRUE(names.count("Hips") && names.count("RightIndexDistal")) << names.size();
  ASSERT_NE(server.vmc(), nullptr);
  EXPECT_EQ(server.vmc()->packets_dropped(), 0u);

  // Both sessions recorded, each in a file of its own inside the folder, whatever its id.
  std::map<std::string, int> recorded;  // session -> poses
  for (const auto& e : std::filesystem::directory_iterator(dir.path() / "takes")) {
    auto records = protocol::read_recording(e.path().string());
    ASSERT_TRUE(records.ok()) << records.status().message();
    for (const auto& r : records.value())
      recorded[std::get<protocol::PoseFrame>(r.message).session] += 1;
  }
  ASSERT_EQ(recorded.size(), 2u);
  EXPECT_EQ(recorded["avatar"], 30);
  EXPECT_EQ(recorded[other.value()->session()], 10);
  EXPECT_TRUE(std::filesystem::exists(dir.path() / "takes" / "avatar.fsnrec"));
  // A session id never leaves the folder.
  auto sink = RecordSink::open((dir.path() / "takes").string());
  ASSERT_TRUE(sink.ok());
  EXPECT_EQ(sink.value()->path_of("../../etc/passwd"),
            (dir.path() / "takes" / "______etc_passwd.fsnrec").string());
}

TEST(Service, CurveEncryptsZeroMqAndAPlainClientGetsNothing) {
  testing::ScopedTempDir dir;
  const std::string key_file = (dir.path() / "server.key").string();
  Result<std::string> server_key = write_curve_key(key_file);
  ASSERT_TRUE(server_key.ok()) << server_key.status().message();
  EXPECT_EQ(std::filesystem::status(key_file).permissions() & std::filesystem::perms::group_read,
            std::filesystem::perms::none);
  ServeParams p = loopback_params();
  p.curve_key_file = key_file;
  Server server(default_model(), p);
  ASSERT_TRUE(server.start().ok());

  client::ClientOptions o = options(p, false, "sealed");
  o.curve_server_key = server_key.value();
  auto sealed = client::Client::connect(o);
  ASSERT_TRUE(sealed.ok()) << sealed.status().message();
  auto sub = client::Subscriber::connect(p.zmq_out, {"sealed"}, server_key.value());
  ASSERT_TRUE(sub.ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_EQ(stream_frames(*sealed.value(), 0, 20), 20);
  int seen = 0;
  while (sub.value()->receive(200)) ++seen;
  EXPECT_GE(seen, 15);

  // Without the key the handshake never completes: no session, no poses.
  client::ClientOptions plain = options(p, false, "plain");
  plain.open_timeout_ms = 800;
  EXPECT_FALSE(client::Client::connect(plain).ok());
  client::ClientOptions wrong = plain;
  char other_public[41], other_secret[41];
  ASSERT_EQ(zmq_curve_keypair(other_public, other_secret), 0);
  wrong.curve_server_key = std::string(other_public, 40);
  EXPECT_FALSE(client::Client::connect(wrong).ok());
  auto plain_sub = client::Subscriber::connect(p.zmq_out, {});
  ASSERT_TRUE(plain_sub.ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_EQ(stream_frames(*sealed.value(), 20, 10), 10);
  EXPECT_FALSE(plain_sub.value()->receive(300).has_value());

  // A key file that is not a key fails at start, naming the file and not echoing its content.
  std::ofstream(dir.path() / "bad.key") << "not-a-key-but-a-secret\n";
  ServeParams q = loopback_params();
  q.curve_key_file = (dir.path() / "bad.key").string();
  Server broken(default_model(), q);
  const Status s = broken.start();
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("bad.key': not a CURVE secret key"), std::string::npos) << s.message();
  EXPECT_EQ(s.message().find("not-a-key-but-a-secret"), std::string::npos);
}

TEST(Params, FlagsConfigAndLoopbackRules) {
  testing::ScopedTempDir dir;
  const std::string config = (dir.path() / "serve.json").string();
  std::ofstream(config) << R"({"max_sessions": 3, "stream": {"hop": 4}})";
  std::vector<std::string> args = {"fusion-serve", "--config", config, "--max-sessions", "5"};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  Result<ServeParams> p = parse_serve_args(static_cast<int>(argv.size()), argv.data());
  ASSERT_TRUE(p.ok()) << p.status().message();
  EXPECT_EQ(p.value().max_sessions, 5);  // the flag wins over the file
  EXPECT_EQ(p.value().stream.hop, 4);

  std::ofstream(config) << R"({"stream": {"tick_budget": 1.5}})";
  p = parse_serve_args(static_cast<int>(argv.size()), argv.data());
  ASSERT_TRUE(p.ok()) << p.status().message();
  EXPECT_DOUBLE_EQ(p.value().stream.tick_budget, 1.5);
  std::ofstream(config) << R"({"stream": {"tick_budget": 0}})";
  p = parse_serve_args(static_cast<int>(argv.size()), argv.data());
  ASSERT_FALSE(p.ok());
  EXPECT_NE(p.status().message().find("tick_budget"), std::string::npos);

  // The answers' smoothing and the feet's creep are settings like the rest, and checked.
  std::ofstream(config)
      << R"({"stream": {"smooth_answers": false, "smoothing_beta": 2, "foot_follow_mps": 0.2}})";
  p = parse_serve_args(static_cast<int>(argv.size()), argv.data());
  ASSERT_TRUE(p.ok()) << p.status().message();
  EXPECT_FALSE(p.value().stream.smoothing.enabled);
  EXPECT_DOUBLE_EQ(p.value().stream.smoothing.beta, 2);
  EXPECT_DOUBLE_EQ(p.value().stream.foot_follow_mps, 0.2);
  std::ofstream(config) << R"({"stream": {"smoothing_min_cutoff_hz": 0}})";
  p = parse_serve_args(static_cast<int>(argv.size()), argv.data());
  ASSERT_FALSE(p.ok());
  EXPECT_NE(p.status().message().find("smoothing_min_cutoff_hz"), std::string::npos);
  // So are the feet's steps.
  std::ofstream(config) << R"({"stream": {"foot_step_m": 0.04, "foot_reach": 1.1}})";
  p = parse_serve_args(static_cast<int>(argv.size()), argv.data());
  ASSERT_TRUE(p.ok()) << p.status().message();
  EXPECT_DOUBLE_EQ(p.value().stream.foot_step_m, 0.04);
  EXPECT_DOUBLE_EQ(p.value().stream.foot_reach, 1.1);
  for (const char* bad :
       {R"({"stream": {"foot_reach": 0.95}})", R"({"stream": {"foot_step_m": -0.1}})"}) {
    std::ofstream(config) << bad;
    p = parse_serve_args(static_cast<int>(argv.size()), argv.data());
    ASSERT_FALSE(p.ok()) << bad;
    EXPECT_NE(p.status().message().find("foot_step_m in [0, 0.5], foot_reach in [1, 1.5]"),
              std::string::npos);
  }
  // The feet's floor.
  std::ofstream(config) << R"({"stream": {"foot_floor_m": 0.03}})";
  p = parse_serve_args(static_cast<int>(argv.size()), argv.data());
  ASSERT_TRUE(p.ok()) << p.status().message();
  EXPECT_DOUBLE_EQ(p.value().stream.foot_floor_m, 0.03);
  for (const auto& [bad, says] :
       {std::pair{R"({"stream": {"foot_floor_m": 0.06}})", "foot_floor_m must be in"},
        std::pair{R"({"stream": {"foot_floor_m": -0.01}})", "foot_floor_m must be in"},
        std::pair{R"({"stream": {"foot_away_m": 0.16}})", "foot_away_m"}}) {
    std::ofstream(config) << bad;
    p = parse_serve_args(static_cast<int>(argv.size()), argv.data());
    ASSERT_FALSE(p.ok()) << bad;
    EXPECT_NE(p.status().message().find(says), std::string::npos) << p.status().message();
  }
  // And the window's speed fit.
  std::ofstream(config) << R"({"stream": {"speed_fit": 0.5, "speed_fit_min_mps": 0.1}})";
  p = parse_serve_args(static_cast<int>(argv.size()), argv.data());
  ASSERT_TRUE(p.ok()) << p.status().message();
  EXPECT_DOUBLE_EQ(p.value().stream.speed_fit, 0.5);
  EXPECT_DOUBLE_EQ(p.value().stream.speed_fit_min_mps, 0.1);
  for (const char* bad : {R"({"stream": {"speed_fit": -0.1}})", R"({"stream": {"speed_fit": 3}})",
                          R"({"stream": {"speed_fit_min_mps": -1}})"}) {
    std::ofstream(config) << bad;
    p = parse_serve_args(static_cast<int>(argv.size()), argv.data());
    ASSERT_FALSE(p.ok()) << bad;
    EXPECT_NE(p.status().message().find("speed_fit and speed_fit_min_mps in [0, 2]"),
              std::string::npos);
  }

  // And the fingertips' weight in the tick.
  std::ofstream(config) << R"({"stream": {"fingertip_weight": 0.1}})";
  p = parse_serve_args(static_cast<int>(argv.size()), argv.data());
  ASSERT_TRUE(p.ok()) << p.status().message();
  EXPECT_DOUBLE_EQ(p.value().stream.fingertip_weight, 0.1);
  std::ofstream(config) << R"({"stream": {"fingertip_weight": -1}})";
  p = parse_serve_args(static_cast<int>(argv.size()), argv.data());
  ASSERT_FALSE(p.ok());
  EXPECT_NE(p.status().message().find("stream.fingertip_weight must be in [0, 10]"),
            std::string::npos);

  // And Adam's decay rates in the tick.
  std::ofstream(config) << R"({"stream": {"adam_beta1": 0.8, "adam_beta2": 0.99}})";
  p = parse_serve_args(static_cast<int>(argv.size()), argv.data());
  ASSERT_TRUE(p.ok()) << p.status().message();
  EXPECT_DOUBLE_EQ(p.value().stream.adam_beta1, 0.8);
  EXPECT_DOUBLE_EQ(p.value().stream.adam_beta2, 0.99);
  for (const char* bad :
       {R"({"stream": {"adam_beta1": 1}})", R"({"stream": {"adam_beta2": -0.1}})"}) {
    std::ofstream(config) << bad;
    p = parse_serve_args(static_cast<int>(argv.size()), argv.data());
    ASSERT_FALSE(p.ok()) << bad;
    EXPECT_NE(p.status().message().find("stream: adam_beta1 and adam_beta2 must be in [0, 1)"),
              std::string::npos)
        << p.status().message();
  }

  std::ofstream(config) << R"({"max_sesions": 3})";
  p = parse_serve_args(static_cast<int>(argv.size()), argv.data());
  ASSERT_FALSE(p.ok());
  EXPECT_NE(p.status().message().find("unknown key 'max_sesions'"), std::string::npos);

  args = {"fusion-serve", "--bind", "0.0.0.0"};
  argv.clear();
  for (auto& a : args) argv.push_back(a.data());
  p = parse_serve_args(static_cast<int>(argv.size()), argv.data());
  ASSERT_FALSE(p.ok());
  EXPECT_NE(p.status().message().find("set a token"), std::string::npos);
  EXPECT_TRUE(is_loopback("tcp://127.0.0.1:5570"));
  EXPECT_FALSE(is_loopback("tcp://0.0.0.0:5570"));

  // The token from a file (a mounted secret): its first line, trimmed; a missing file is named.
  const std::string token = (dir.path() / "token").string();
  std::ofstream(token) << "  s3cret \nignored\n";
  args = {"fusion-serve", "--bind", "0.0.0.0", "--token-file", token, "--drain-notice", "2"};
  argv.clear();
  for (auto& a : args) argv.push_back(a.data());
  p = parse_serve_args(static_cast<int>(argv.size()), argv.data());
  ASSERT_TRUE(p.ok()) << p.status().message();
  EXPECT_EQ(p.value().token, "s3cret");
  EXPECT_EQ(p.value().drain_notice_s, 2);
  args = {"fusion-serve", "--token-file", token, "--token", "flag-wins"};
  argv.clear();
  for (auto& a : args) argv.push_back(a.data());
  p = parse_serve_args(static_cast<int>(argv.size()), argv.data());
  ASSERT_TRUE(p.ok()) << p.status().message();
  EXPECT_EQ(p.value().token, "flag-wins");
  args = {"fusion-serve", "--token-file", token + ".missing"};
  argv.clear();
  for (auto& a : args) argv.push_back(a.data());
  p = parse_serve_args(static_cast<int>(argv.size()), argv.data());
  ASSERT_FALSE(p.ok());
  EXPECT_NE(p.status().message().find("token.missing"), std::string::npos) << p.status().message();
}

}  // namespace
}  // namespace fusion::service
