// The client library for apps: one session's tracker frames to fusion-serve and its poses back,
// over ZeroMQ (tcp://, ipc://) or WebSocket (ws://), and subscribers that watch sessions' poses.
// It links the protocol and the transports only (no LibTorch).
//
// A client survives the service restarting: when the service answers that it does not know the
// session (a new process), the client opens it again by itself and carries on; over WebSocket
// it also reconnects a dropped connection every `reconnect_ms`.
//
// Not thread-safe: one thread uses a Client (the WebSocket client runs its own I/O thread).
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/status.h"
#include "protocol/messages.h"

namespace fusion::client {

struct ClientOptions {
  std::string endpoint;  // "tcp://127.0.0.1:5570" (the ROUTER) or "ws://127.0.0.1:8080"
  std::string session;   // the session id; over ZeroMQ also the routing id. Empty: assigned
  std::string client_name = "fusion-client";
  std::string token;
  float body_height_m = 0;
  uint32_t inputs = protocol::kHead | protocol::kLeftWrist | protocol::kRightWrist |
                    protocol::kLeftFingertips | protocol::kRightFingertips;
  int open_timeout_ms = 5000;  // connect() waits this long for the service to accept
  int reconnect_ms = 500;
  // ZeroMQ with CURVE: the service's public key (Z85, 40 characters; fusion-serve logs it). The
  // client makes a key pair of its own per connection. Empty: plain TCP.
  std::string curve_server_key;
};

class Client {
 public:
  virtual ~Client() = default;

  // Connects and opens the session; fails with kFailedPrecondition and the service's answer
  // when it refuses the session (wrong token, full), with kIoError when no answer comes within
  // open_timeout_ms.
  static Result<std::unique_ptr<Client>> connect(const ClientOptions& options);

  virtual Status send(const protocol::TrackerFrame& frame) = 0;
  // Asks the body to act out the service's contact plan `name` ("clap_twice") from delay_s after
  // the newest frame sent, while tracking goes on; an unknown name comes back as an Error.
  virtual Status act(const std::string& name, float delay_s = 0) = 0;
  // The next message from the service (a PoseFrame, or an Error about a frame), or none within
  // timeout_ms. Session bookkeeping (re-opening after a restart, acks) is handled inside.
  virtual std::optional<protocol::Message> receive(int timeout_ms) = 0;
  // The session id the service uses.
  virtual const std::string& session() const = 0;
  // Times the client re-opened its session (a service restart, a dropped connection).
  virtual int reopened() const = 0;
};

// Watches poses: a ZeroMQ SUB on the service's PUB endpoint ("tcp://...:5571"), or a WebSocket
// Subscribe ("ws://..."). sessions empty: all sessions.
class Subscriber {
 public:
  virtual ~Subscriber() = default;
  static Result<std::unique_ptr<Subscriber>> connect(const std::string& endpoint,
                                                     const std::vector<std::string>& sessions,
                                                     const std::string& curve_server_key = "");
  // The next pose, or none within timeout_ms.
  virtual std::optional<protocol::PoseFrame> receive(int timeout_ms) = 0;
};

}  // namespace fusion::client
