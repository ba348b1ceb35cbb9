#include "service/zmq_transport.h"

#include <sys/eventfd.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <set>

#include "core/clock.h"
#include "core/log.h"
#include "core/strings.h"
#include "protocol/codec.h"
#include "service/scheduler.h"

namespace fusion::service {
namespace {

constexpr size_t kMaxOutbox = 256;  // poses waiting for the PUB; older ones are dropped

}  // namespace

ZmqTransport::ZmqTransport(const ServeParams& params, SessionManager* sessions, Metrics* metrics,
                           const Fanout* fanout)
    : params_(params),
      sessions_(sessions),
      metrics_(metrics),
      fanout_(fanout),
      dispatcher_(params, sessions, metrics, fanout),
      context_(1),
      router_(context_, zmq::socket_type::router),
      pub_(context_, zmq::socket_type::pub),
      monitor_(context_, zmq::socket_type::pair) {}

ZmqTransport::~ZmqTransport() {
  stop();
  if (wake_fd_ >= 0) ::close(wake_fd_);
}

Status ZmqTransport::start() {
  std::string curve_public;
  if (!params_.curve_key_file.empty()) {
    FUSION_ASSIGN_OR_RETURN(const auto keys, read_curve_key(params_.curve_key_file));
    curve_public = keys.first;
    try {
      for (zmq::socket_t* s : {&router_, &pub_}) {
        s->set(zmq::sockopt::curve_server, 1);
        s->set(zmq::sockopt::curve_secretkey, keys.second);
      }
    } catch (const zmq::error_t& e) {
      return Status::error(ErrorCode::kUnsupported, cat("ZeroMQ CURVE: ", e.what()));
    }
  }
  try {
    router_.set(zmq::sockopt::router_handover, 1);
    router_.set(zmq::sockopt::router_mandatory, 1);
    // libzmq drops a peer that sends more than this; below it, the codec's own limit answers
    // an oversized message with an error on the same connection.
    router_.set(zmq::sockopt::maxmsgsize,
                static_cast<int64_t>(std::max(1 << 20, 4 * params_.max_message_bytes)));
    router_.set(zmq::sockopt::linger, 0);
    router_.set(zmq::sockopt::sndhwm, 64);
    router_.set(zmq::sockopt::sndtimeo, 0);
    router_.set(zmq::sockopt::heartbeat_ivl, 2000);
    router_.set(zmq::sockopt::heartbeat_timeout, 6000);
    // Connections counted from the ROUTER's own events (a drain waits for them to go), watched
    // from before the bind so that no connection's ACCEPTED is missed.
    const std::string monitor = cat("inproc://fusion-router-monitor-", this);
    if (zmq_socket_monitor(router_.handle(), monitor.c_str(),
                           ZMQ_EVENT_ACCEPTED | ZMQ_EVENT_DISCONNECTED) != 0)
      throw zmq::error_t();
    monitor_.connect(monitor);
    router_.bind(params_.zmq_in);
    pub_.set(zmq::sockopt::linger, 0);
    pub_.set(zmq::sockopt::sndhwm, 64);  // a slow subscriber loses poses, never slows others
    pub_.bind(params_.zmq_out);
  } catch (const zmq::error_t& e) {
    return Status::error(ErrorCode::kIoError, cat("ZeroMQ: cannot bind ", params_.zmq_in, " / ",
                                                  params_.zmq_out, ": ", e.what()));
  }
  wake_fd_ = ::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (wake_fd_ < 0) return Status::error(ErrorCode::kIoError, "eventfd failed");
  running_ = true;
  thread_ = std::thread([this] { run(); });
  log::info("zmq", "tracker frames in on ", params_.zmq_in, " (ROUTER), poses out on ",
            params_.zmq_out, " (PUB)",
            curve_public.empty()
                ? std::string()
                : cat(", CURVE encrypted: clients use the server key ", curve_public));
  return ok_status();
}

void ZmqTransport::stop() {
  if (!running_.exchange(false)) return;
  const uint64_t one = 1;
  [[maybe_unused]] const auto n = ::write(wake_fd_, &one, sizeof one);
  if (thread_.joinable()) thread_.join();
}

void ZmqTransport::publish(const std::string& session, const PublishedPose& pose) {
  {
    std::lock_guard lock(mutex_);
    if (outbox_.size() >= kMaxOutbox) outbox_.pop_front();
    outbox_.emplace_back(session, pose.bytes);
  }
  const uint64_t one = 1;
  [[maybe_unused]] const auto n = ::write(wake_fd_, &one, sizeof one);
}

void ZmqTransport::tell_reconnect() {
  tell_reconnect_ = true;
  const uint64_t one = 1;
  [[maybe_unused]] const auto n = ::write(wake_fd_, &one, sizeof one);
}

void ZmqTransport::take_monitor_events() {
  for (;;) {
    zmq::message_t event, endpoint;
    if (!monitor_.recv(event, zmq::recv_flags::dontwait)) return;
    if (event.more()) (void)monitor_.recv(endpoint);
    if (event.size() < sizeof(uint16_t)) continue;
    uint16_t id = 0;
    std::memcpy(&id, event.data(), sizeof id);
    if (id == ZMQ_EVENT_ACCEPTED) ++connected_;
    if (id == ZMQ_EVENT_DISCONNECTED) connected_ = std::max(0, connected_ - 1);
  }
}

void ZmqTransport::reply(const std::string& identity, const std::vector<uint8_t>& bytes) {
  try {
    if (!router_.send(zmq::buffer(identity), zmq::send_flags::sndmore | zmq::send_flags::dontwait))
      return;
    (void)router_.send(zmq::buffer(bytes), zmq::send_flags::dontwait);
  } catch (const zmq::error_t& e) {
    // EHOSTUNREACH: the client went away; its session stays until it times out.
    log::debug("zmq", "reply to a gone client dropped: ", e.what());
  }
}

void ZmqTransport::handle(const std::string& identity, const zmq::message_t& payload) {
  // A DEALER's routing id is its session's, whatever its SessionOpen says.
  Peer peer{Transport::kZmq, session_id(identity), true, false, {}};
  identities_.try_emplace(peer.session, identity);  // copied once a session, not a frame
  if (identities_.size() > 4 * static_cast<size_t>(params_.max_sessions) + 64) {
    // Only the open sessions' clients are told at a drain; forget the rest.
    std::set<std::string> open;
    for (const protocol::SessionInfo& s : sessions_->list().sessions) open.insert(s.session);
    std::erase_if(identities_, [&](const auto& e) { return !open.count(e.first); });
  }
  dispatcher_.handle({static_cast<const uint8_t*>(payload.data()), payload.size()}, steady_now_us(),
                     &peer, [&](const Buffer& bytes) { reply(identity, *bytes); });
}

void ZmqTransport::run() {
  std::deque<std::pair<std::string, Buffer>> outgoing;
  while (running_) {
    zmq::pollitem_t items[] = {{router_.handle(), 0, ZMQ_POLLIN, 0},
                               {nullptr, wake_fd_, ZMQ_POLLIN, 0},
                               {monitor_.handle(), 0, ZMQ_POLLIN, 0}};
    try {
      zmq::poll(items, 3, std::chrono::milliseconds(200));
    } catch (const zmq::error_t& e) {
      if (e.num() == EINTR) continue;
      log::error("zmq", "poll failed: ", e.what());
      break;
    }
    if (items[0].revents & ZMQ_POLLIN) {
      // Up to a burst of messages, so the outbox is not starved.
      for (int i = 0; i < 64; ++i) {
        zmq::message_t identity, payload;
        if (!router_.recv(identity, zmq::recv_flags::dontwait)) break;
        if (!identity.more()) continue;
        (void)router_.recv(payload);
        bool extra = payload.more();
        while (extra) {  // a client that sent several parts: drop the rest
          zmq::message_t part;
          (void)router_.recv(part);
          extra = part.more();
        }
        handle(identity.to_string(), payload);
      }
    }
    if (items[1].revents & ZMQ_POLLIN) {
      uint64_t count = 0;
      [[maybe_unused]] const auto n = ::read(wake_fd_, &count, sizeof count);
    }
    if (items[2].revents & ZMQ_POLLIN) take_monitor_events();
    if (tell_reconnect_.exchange(false)) {
      const std::vector<uint8_t> close = protocol::encode(reconnect_close());
      const int64_t now = steady_now_us();
      for (const auto& [session, identity] : identities_)
        if (sessions_->should_tell(session, now)) reply(identity, close);
    }
    {
      std::lock_guard lock(mutex_);
      outgoing.swap(outbox_);
    }
    for (const auto& [session, pose] : outgoing) {
      const std::string topic = protocol::pose_topic(session);
      try {
        if (pub_.send(zmq::buffer(topic), zmq::send_flags::sndmore | zmq::send_flags::dontwait))
          (void)pub_.send(zmq::buffer(*pose), zmq::send_flags::dontwait);
      } catch (const zmq::error_t& e) {
        log::warning("zmq", "publish failed: ", e.what());
      }
    }
    outgoing.clear();
  }
}

}  // namespace fusion::service
