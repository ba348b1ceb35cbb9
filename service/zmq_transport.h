// ZeroMQ: tracker frames in on a ROUTER (each client a DEALER whose routing id is its session
// id; a reconnecting id takes the session over), the answering pose straight back to that
// DEALER, and every pose out on a PUB with the session's fixed-length topic
// (protocol::pose_topic). One thread owns both sockets; other threads hand it poses through a
// queue and an eventfd it polls.
#pragma once

#include <atomic>
#include <deque>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <zmq.hpp>

#include "core/status.h"
#include "service/dispatcher.h"
#include "service/fanout.h"
#include "service/metrics.h"
#include "service/params.h"
#include "service/sessions.h"

namespace fusion::service {

class ZmqTransport : public PoseSink {
 public:
  ZmqTransport(const ServeParams& params, SessionManager* sessions, Metrics* metrics,
               const Fanout* fanout);
  ~ZmqTransport() override;

  // Binds both endpoints (a taken port fails here) and starts the thread.
  Status start();
  void stop();
  void publish(const std::string& session, const PublishedPose& pose) override;
  // Sends every client that has spoken reconnect_close() (a drain), from the socket's thread.
  void tell_reconnect();
  // TCP (or IPC) connections to the ROUTER now, from its socket monitor.
  int connections() const { return connected_.load(); }

 private:
  void take_monitor_events();
  void run();
  void handle(const std::string& identity, const zmq::message_t& payload);
  void reply(const std::string& identity, const std::vector<uint8_t>& bytes);

  const ServeParams& params_;
  SessionManager* sessions_;
  Metrics* metrics_;
  const Fanout* fanout_;
  Dispatcher dispatcher_;
  zmq::context_t context_;
  zmq::socket_t router_, pub_;
  zmq::socket_t monitor_;  // PAIR: the ROUTER's accepted and disconnected events
  std::atomic<int> connected_{0};
  std::atomic<bool> tell_reconnect_{false};
  std::map<std::string, std::string> identities_;  // session id -> routing id; thread only
  int wake_fd_ = -1;
  std::atomic<bool> running_{false};
  std::thread thread_;
  std::mutex mutex_;
  std::deque<std::pair<std::string, Buffer>> outbox_;
};

}  // namespace fusion::service
