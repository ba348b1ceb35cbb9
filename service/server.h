// The whole service around one loaded model: sessions, the optimiser thread and both transports,
// started and stopped together. fusion-serve is this plus flags and signals; tests run it
// in-process on loopback ports.
#pragma once

#include <functional>
#include <memory>

#include "core/status.h"
#include "service/exports.h"
#include "service/fanout.h"
#include "service/health.h"
#include "service/metrics.h"
#include "service/params.h"
#include "service/scheduler.h"
#include "service/sessions.h"
#include "service/ws_transport.h"
#include "service/zmq_transport.h"
#include "stream/solver.h"

namespace fusion::service {

class Server {
 public:
  Server(const stream::StreamModel& model, ServeParams params);
  ~Server() { stop(); }

  Status start();  // binds everything or fails saying what could not be bound
  void stop();     // idempotent

  // Hands every client on to other instances before a stop (SIGTERM): /ready fails at once, so
  // the balancer sends no new sessions here; after notice_s (the balancer's time to notice) the
  // sessions are closed and every client is told Close{reconnect}; then waits until no client
  // is connected, timeout_s has passed, or `interrupted` says so (a second signal). Returns the
  // connections still open at the end. stop() follows.
  int drain(double notice_s, double timeout_s, const std::function<bool()>& interrupted);

  int http_port() const { return ws_.port(); }
  const VmcSink* vmc() const { return vmc_.get(); }  // null without params.vmc
  const Metrics& metrics() const { return metrics_; }
  const Health& health() const { return health_; }
  int connections() const { return zmq_.connections() + ws_.connections(); }
  SessionManager& sessions() { return sessions_; }

 private:
  const stream::StreamModel& model_;
  ServeParams params_;
  Metrics metrics_;
  SessionManager sessions_;
  Health health_;
  Fanout fanout_;
  ZmqTransport zmq_;
  WsTransport ws_;
  Scheduler scheduler_;
  std::unique_ptr<VmcSink> vmc_;
  std::unique_ptr<RecordSink> recorder_;
  bool started_ = false;
};

// Loads the prior and solves one window, so the first client does not pay for it and a broken
// model fails now rather than in a session.
Result<std::unique_ptr<stream::StreamModel>> load_model(const ServeParams& params);

}  // namespace fusion::service
