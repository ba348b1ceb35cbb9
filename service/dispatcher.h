// One path for every client message, whichever transport brought it: decode (with the
// service's limits), then SessionOpen, TrackerFrame, Action, Close or Subscribe against the
// sessions, the answering pose fanned out to every watcher. The transports keep only framing,
// queues and wake-ups: each hands a message here with the Peer it came from, and sends what
// `reply` is given, in order.
#pragma once

#include <cstdint>
#include <functional>
#include <set>
#include <span>
#include <string>
#include <vector>

#include "service/fanout.h"
#include "service/metrics.h"
#include "service/params.h"
#include "service/sessions.h"

namespace fusion::service {

// A client connection as the dispatcher sees it.
struct Peer {
  Transport transport = Transport::kZmq;
  // The session it drives; empty: none yet. A ZeroMQ peer's is its routing id's, fixed (its
  // SessionOpen cannot name another); a WebSocket peer's is the one its SessionOpen opened.
  std::string session;
  bool fixed_session = false;
  bool watching = false;          // sent Subscribe (WebSocket watchers get poses pushed)
  std::set<std::string> watched;  // empty while watching: every session
  bool told = false;              // sent reconnect_close() (a drain); WebSocket peers only
};

// What a draining instance tells its clients: connect again (through the balancer, to another
// instance) and reopen the session there.
protocol::Close reconnect_close();

class Dispatcher {
 public:
  Dispatcher(const ServeParams& params, SessionManager* sessions, Metrics* metrics,
             const Fanout* fanout);

  // An encoded answer, shared: the pose's bytes go to the asking client and to every watcher
  // without a copy.
  using Reply = std::function<void(const Buffer&)>;
  // One message from `peer`, received at received_us (steady clock). Every answer (the pose, a
  // session list, or an error naming what was wrong) goes to `reply`; nothing throws, and a bad
  // message costs only itself. While the sessions drain, a message but a Close is answered with
  // reconnect_close() instead: once a WebSocket connection (which the transport then closes),
  // at most once a second a ZeroMQ session (frames in flight do not each bounce it).
  void handle(std::span<const uint8_t> bytes, int64_t received_us, Peer* peer,
              const Reply& reply) const;

 private:
  const ServeParams& params_;
  SessionManager* sessions_;
  Metrics* metrics_;
  const Fanout* fanout_;
};

}  // namespace fusion::service
