// WebSocket and HTTP on one port (libwebsockets): the same binary messages as ZeroMQ on the
// subprotocol protocol::kWebSocketProtocol, the viewer's files from web_root, /metrics, and the
// balancer's /ready and /live (health.h).
//
// A connection either drives a session (SessionOpen, then TrackerFrames, each answered with its
// PoseFrame) or watches (Subscribe: the poses of some or all sessions, and a SessionList
// whenever the sessions change), or both. A watcher that reads slowly gets the newest pose of
// each session it watches, never a backlog. One lws service thread owns every connection;
// publish() from other threads goes through a queue and lws_cancel_service().
#pragma once

#include <atomic>
#include <deque>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>

#include "core/status.h"
#include "service/dispatcher.h"
#include "service/fanout.h"
#include "service/health.h"
#include "service/metrics.h"
#include "service/params.h"
#include "service/sessions.h"

struct lws;
struct lws_context;

namespace fusion::service {

class WsTransport : public PoseSink {
 public:
  WsTransport(const ServeParams& params, SessionManager* sessions, Metrics* metrics,
              const Fanout* fanout, const Health* health);
  ~WsTransport() override;

  Status start();  // binds (a taken port fails here) and starts the service thread
  void stop();
  int port() const { return port_; }
  void publish(const std::string& session, const PublishedPose& pose) override;
  // Sends every WebSocket connection reconnect_close() (a drain), from the service thread.
  void tell_reconnect();
  int connections() const { return connected_.load(); }  // WebSocket connections open now

  struct Connection;

 private:
  struct Callbacks;  // the lws callbacks, in the .cc
  friend struct Callbacks;
  void on_message(Connection* c, const std::vector<uint8_t>& bytes);
  void enqueue(Connection* c, Buffer bytes);
  void drain_inbox();
  void send_session_lists();
  bool origin_allowed(lws* wsi) const;

  const ServeParams& params_;
  SessionManager* sessions_;
  Metrics* metrics_;
  const Fanout* fanout_;
  const Health* health_;
  Dispatcher dispatcher_;
  struct Mounts;  // the lws mount table, which must outlive the context
  std::unique_ptr<Mounts> mounts_;
  lws_context* context_ = nullptr;
  int port_ = 0;
  std::string host_;
  std::string body_;  // the answer body's mesh for /body (body_mesh.h); empty: 404
  std::atomic<bool> running_{false};
  std::thread thread_;
  std::mutex mutex_;
  std::deque<std::pair<std::string, Buffer>> inbox_;
  std::set<Connection*> connections_;  // service thread only
  std::atomic<int> connected_{0};      // its size, for other threads
  std::atomic<bool> tell_reconnect_{false};
  std::string last_list_;  // the SessionList watchers last got, encoded
  int64_t last_list_check_us_ = 0;
};

}  // namespace fusion::service
