// The session protocol both client transports speak, written once: the SessionOpen a client
// sends, the wait for the service's answer to it, and the receive loop that takes acks and
// re-opens a session a restarted service lost or a draining instance handed on. A transport
// supplies only `read` (the next decoded message within a time, or none) and how to send.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>

#include "core/status.h"
#include "protocol/messages.h"
#include "service/client/client.h"

namespace fusion::client {

using Read = std::function<std::optional<protocol::Message>(int timeout_ms)>;

// The SessionOpen for `session` (empty: the service assigns one).
protocol::SessionOpen session_open(const ClientOptions& options, const std::string& session);

// Waits up to options.open_timeout_ms for the answer to a SessionOpen already sent: the session
// id the service gave (empty: the one asked for); kFailedPrecondition with the service's text when
// it refused, kIoError when nothing came.
Result<std::string> await_open(const ClientOptions& options, const Read& read);

// The next message for the app within timeout_ms: acks are taken; a kNoSession error (the
// service restarted) calls `reopen`, and a Close with reconnect (the instance is draining)
// calls `move` (connect again, through the balancer, and reopen); neither is passed on.
std::optional<protocol::Message> receive_within(int timeout_ms, const Read& read,
                                                const std::function<void()>& reopen,
                                                const std::function<void()>& move);

// Every frame in flight when the service lost a session comes back with kNoSession: one reopen
// answers them all. True at most once within `ms`.
class OnceWithin {
 public:
  explicit OnceWithin(int ms) : ms_(ms) {}
  bool operator()();

 private:
  int ms_;
  std::chrono::steady_clock::time_point last_{};
};

// A session id of the client's own (over WebSocket it goes in the URL, so a balancer can hash
// it): "c-" and 16 random hex digits.
std::string new_session_id();

}  // namespace fusion::client
