// The whole service around one loaded model: sessions, the optimiser thread and both transports,
// started and stopped together. fusion-serve is this plus flags and signals; tests run it
// in-process on loopback ports.
#pragma once

#include <memory>

#include "core/status.h"
#include "service/exports.h"
#include "service/fanout.h"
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

  int http_port() const { return ws_.port(); }
  const VmcSink* vmc() const { return vmc_.get(); }  // null without params.vmc
  const Metrics& metrics() const { return metrics_; }
  SessionManager& sessions() { return sessions_; }

 private:
  const stream::StreamModel& model_;
  ServeParams params_;
  Metrics metrics_;
  SessionManager sessions_;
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
