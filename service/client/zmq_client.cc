// ZeroMQ client and subscriber.
#include <algorithm>
#include <chrono>
#include <zmq.hpp>

#include "core/strings.h"
#include "protocol/codec.h"
#include "service/client/client.h"
#include "service/client/session_protocol.h"
#include "service/client/transports.h"

namespace fusion::client {
namespace {

// A CURVE client towards a server whose public key is `server_key` (Z85), with a fresh key pair.
Status use_curve(zmq::socket_t& socket, const std::string& server_key) {
  if (server_key.empty()) return ok_status();
  if (server_key.size() != 40)
    return Status::error(
        ErrorCode::kInvalidArgument,
        cat("curve_server_key: expected 40 Z85 characters, got ", server_key.size()));
  char public_key[41], secret_key[41];
  if (zmq_curve_keypair(public_key, secret_key) != 0)
    return Status::error(ErrorCode::kUnsupported, "this libzmq has no CURVE support");
  socket.set(zmq::sockopt::curve_serverkey, server_key);
  socket.set(zmq::sockopt::curve_publickey, std::string(public_key, 40));
  socket.set(zmq::sockopt::curve_secretkey, std::string(secret_key, 40));
  return ok_status();
}

class ZmqClient final : public Client {
 public:
  explicit ZmqClient(const ClientOptions& o)
      : options_(o), context_(1), socket_(context_, zmq::socket_type::dealer) {}

  Status start() {
    // A routing id of our own, so a reconnect resumes.
    if (options_.session.empty()) options_.session = new_session_id();
    session_ = options_.session;
    try {
      socket_.set(zmq::sockopt::routing_id, options_.session);
      socket_.set(zmq::sockopt::linger, 0);
      socket_.set(zmq::sockopt::sndhwm, 32);
      // A dropped connection is tried again soon (a balancer sends it to a live instance),
      // then less and less often, up to every reconnect_ms.
      socket_.set(zmq::sockopt::reconnect_ivl, std::min(50, options_.reconnect_ms));
      socket_.set(zmq::sockopt::reconnect_ivl_max, options_.reconnect_ms);
      FUSION_RETURN_IF_ERROR(use_curve(socket_, options_.curve_server_key));
      socket_.connect(options_.endpoint);
    } catch (const zmq::error_t& e) {
      return Status::error(ErrorCode::kIoError, cat(options_.endpoint, ": ", e.what()));
    }
    FUSION_RETURN_IF_ERROR(send_open());
    FUSION_ASSIGN_OR_RETURN(const std::string given,
                            await_open(options_, [this](int ms) { return read(ms); }));
    if (!given.empty()) session_ = given;
    return ok_status();
  }

  Status send(const protocol::TrackerFrame& frame) override {
    return send_bytes(protocol::encode(frame));
  }
  Status act(const std::string& name, float delay_s) override {
    return send_bytes(protocol::encode(protocol::Action{name, delay_s}));
  }

  std::optional<protocol::Message> receive(int timeout_ms) override {
    return receive_within(
        timeout_ms, [this](int ms) { return read(ms); },
        [this] {
          if (!reopen_due_()) return;
          ++reopened_;
          (void)send_open();
        },
        [this] { move(); });
  }

  const std::string& session() const override { return session_; }
  int reopened() const override { return reopened_; }

 private:
  // A new connection to the endpoint (a balancer sends it to an instance that is not
  // draining), and the session opened again there.
  void move() {
    ++reopened_;
    try {
      socket_.disconnect(options_.endpoint);
      socket_.connect(options_.endpoint);
    } catch (const zmq::error_t&) {
      return;  // the next frame's answer says what is wrong
    }
    (void)send_open();
  }

  Status send_open() {
    return send_bytes(protocol::encode(session_open(options_, options_.session)));
  }

  Status send_bytes(const std::vector<uint8_t>& bytes) {
    try {
      if (!socket_.send(zmq::buffer(bytes), zmq::send_flags::dontwait))
        return Status::error(ErrorCode::kResourceExhausted,
                             "the service is not taking frames (not connected or not reading)");
    } catch (const zmq::error_t& e) {
      return Status::error(ErrorCode::kIoError, e.what());
    }
    return ok_status();
  }

  std::optional<protocol::Message> read(int64_t timeout_ms) {
    zmq::pollitem_t item{socket_.handle(), 0, ZMQ_POLLIN, 0};
    zmq::poll(&item, 1, std::chrono::milliseconds(timeout_ms));
    if (!(item.revents & ZMQ_POLLIN)) return std::nullopt;
    zmq::message_t m;
    if (!socket_.recv(m, zmq::recv_flags::dontwait)) return std::nullopt;
    Result<protocol::Message> decoded =
        protocol::decode({static_cast<const uint8_t*>(m.data()), m.size()});
    if (!decoded.ok()) return std::nullopt;  // the service only sends what it built
    return std::move(decoded).value();
  }

  ClientOptions options_;
  std::string session_;
  int reopened_ = 0;
  OnceWithin reopen_due_{100};
  zmq::context_t context_;
  zmq::socket_t socket_;
};

class ZmqSubscriber final : public Subscriber {
 public:
  ZmqSubscriber() : context_(1), socket_(context_, zmq::socket_type::sub) {}

  Status start(const std::string& endpoint, const std::vector<std::string>& sessions,
               const std::string& curve_server_key) {
    try {
      FUSION_RETURN_IF_ERROR(use_curve(socket_, curve_server_key));
      socket_.set(zmq::sockopt::linger, 0);
      socket_.set(zmq::sockopt::rcvhwm, 64);
      if (sessions.empty()) socket_.set(zmq::sockopt::subscribe, "");
      for (const std::string& s : sessions)
        socket_.set(zmq::sockopt::subscribe, protocol::pose_topic(s));
      socket_.connect(endpoint);
    } catch (const zmq::error_t& e) {
      return Status::error(ErrorCode::kIoError, cat(endpoint, ": ", e.what()));
    }
    return ok_status();
  }

  std::optional<protocol::PoseFrame> receive(int timeout_ms) override {
    zmq::pollitem_t item{socket_.handle(), 0, ZMQ_POLLIN, 0};
    zmq::poll(&item, 1, std::chrono::milliseconds(timeout_ms));
    if (!(item.revents & ZMQ_POLLIN)) return std::nullopt;
    zmq::message_t topic, body;
    if (!socket_.recv(topic, zmq::recv_flags::dontwait) || !topic.more()) return std::nullopt;
    (void)socket_.recv(body);
    Result<protocol::Message> m =
        protocol::decode({static_cast<const uint8_t*>(body.data()), body.size()});
    if (!m.ok()) return std::nullopt;
    if (auto* pose = std::get_if<protocol::PoseFrame>(&m.value())) return std::move(*pose);
    return std::nullopt;
  }

 private:
  zmq::context_t context_;
  zmq::socket_t socket_;
};

}  // namespace

Result<std::unique_ptr<Client>> connect_zmq(const ClientOptions& options) {
  auto c = std::make_unique<ZmqClient>(options);
  FUSION_RETURN_IF_ERROR(c->start());
  return std::unique_ptr<Client>(std::move(c));
}

Result<std::unique_ptr<Subscriber>> subscribe_zmq(const std::string& endpoint,
                                                  const std::vector<std::string>& sessions,
                                                  const std::string& curve_server_key) {
  auto s = std::make_unique<ZmqSubscriber>();
  FUSION_RETURN_IF_ERROR(s->start(endpoint, sessions, curve_server_key));
  return std::unique_ptr<Subscriber>(std::move(s));
}

Result<std::unique_ptr<Client>> Client::connect(const ClientOptions& options) {
  if (options.endpoint.rfind("ws://", 0) == 0) return connect_ws(options);
  return connect_zmq(options);
}

Result<std::unique_ptr<Subscriber>> Subscriber::connect(const std::string& endpoint,
                                                        const std::vector<std::string>& sessions,
                                                        const std::string& curve_server_key) {
  if (endpoint.rfind("ws://", 0) == 0) return subscribe_ws(endpoint, sessions);
  return subscribe_zmq(endpoint, sessions, curve_server_key);
}

}  // namespace fusion::client
