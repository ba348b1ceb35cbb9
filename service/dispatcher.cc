#include "service/dispatcher.h"

#include "core/clock.h"
#include "core/log.h"
#include "core/strings.h"
#include "protocol/codec.h"

namespace fusion::service {
namespace {

const char* tag(Transport t) { return t == Transport::kZmq ? "zmq" : "ws"; }

Buffer encoded(const protocol::Message& m) { return shared(protocol::encode(m)); }

}  // namespace

protocol::Close reconnect_close() {
  return {"this instance is draining (a restart or scale-in): reconnect and reopen the session",
          true};
}

Dispatcher::Dispatcher(const ServeParams& params, SessionManager* sessions, Metrics* metrics,
                       const Fanout* fanout)
    : params_(params), sessions_(sessions), metrics_(metrics), fanout_(fanout) {}

void Dispatcher::handle(std::span<const uint8_t> bytes, int64_t received_us, Peer* peer,
                        const Reply& reply) const {
  const auto error = [&](protocol::WireError code, const std::string& text) {
    reply(encoded(protocol::ErrorMessage{code, text}));
  };
  protocol::Limits limits;
  limits.max_bytes = static_cast<size_t>(params_.max_message_bytes);
  Result<protocol::Message> m = protocol::decode(bytes, limits);
  if (!m.ok()) {
    metrics_->bad_messages++;
    log::warning(tag(peer->transport), "session '", peer->session, "': ", m.status().message());
    error(protocol::WireError::kBadMessage, m.status().message());
    return;
  }
  if (sessions_->draining() && !std::holds_alternative<protocol::Close>(m.value())) {
    const bool tell =
        peer->fixed_session ? sessions_->should_tell(peer->session, received_us) : !peer->told;
    peer->told = true;
    if (tell) reply(encoded(reconnect_close()));
    return;
  }
  if (auto* open = std::get_if<protocol::SessionOpen>(&m.value())) {
    const std::string& asked = peer->fixed_session ? peer->session : open->session;
    Result<std::string> id = sessions_->open(asked, *open, peer->transport, received_us);
    if (!id.ok()) {
      log::warning(tag(peer->transport), "session '", asked, "' refused: ", id.status().message());
      error(wire_error(id.status()), id.status().message());
      return;
    }
    peer->session = id.value();
    protocol::SessionList ack;
    for (const protocol::SessionInfo& s : sessions_->list().sessions)
      if (s.session == peer->session) ack.sessions.push_back(s);
    reply(encoded(ack));
  } else if (auto* frame = std::get_if<protocol::TrackerFrame>(&m.value())) {
    if (peer->session.empty()) {
      error(protocol::WireError::kNoSession, "send SessionOpen before tracker frames");
      return;
    }
    Result<protocol::PoseFrame> pose = sessions_->frame(peer->session, *frame, received_us);
    if (!pose.ok()) {
      error(wire_error(pose.status()), pose.status().message());
      return;
    }
    Buffer answer = encoded(pose.value());
    reply(answer);
    metrics_->poses_out++;
    metrics_->frame_latency.observe_us(steady_now_us() - received_us);
    fanout_->publish(peer->session, {pose.value(), std::move(answer)});
  } else if (auto* action = std::get_if<protocol::Action>(&m.value())) {
    if (Status st = sessions_->act(peer->session, *action); !st.ok())
      error(wire_error(st), st.message());
  } else if (std::holds_alternative<protocol::Close>(m.value())) {
    if (!peer->session.empty()) sessions_->close(peer->session);
    if (!peer->fixed_session) peer->session.clear();
  } else if (auto* sub = std::get_if<protocol::Subscribe>(&m.value())) {
    peer->watching = true;
    peer->watched = {sub->sessions.begin(), sub->sessions.end()};
    reply(encoded(sessions_->list()));
  } else {
    error(protocol::WireError::kBadMessage,
          cat(protocol::message_name(m.value()), " is not something a client sends"));
  }
}

}  // namespace fusion::service
