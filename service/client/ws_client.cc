// WebSocket client and subscriber (libwebsockets, client side): one I/O thread per connection
// that connects, reassembles incoming messages, writes the queued ones, and reconnects after
// reconnect_ms whenever the connection drops, greeting the service again (SessionOpen or
// Subscribe) each time.
#include <libwebsockets.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <utility>

#include "core/strings.h"
#include "protocol/codec.h"
#include "service/client/client.h"
#include "service/client/session_protocol.h"
#include "service/client/transports.h"

namespace fusion::client {
namespace {

using Bytes = std::vector<uint8_t>;

class WsLink {
 public:
  WsLink(std::string host, int port, std::string path, int reconnect_ms)
      : host_(std::move(host)), port_(port), path_(std::move(path)), reconnect_ms_(reconnect_ms) {}

  ~WsLink() {
    running_ = false;
    if (context_ != nullptr) lws_cancel_service(context_);
    if (thread_.joinable()) thread_.join();
    if (context_ != nullptr) lws_context_destroy(context_);
  }

  // The message sent first on every (re)connection.
  void set_hello(std::function<Bytes()> hello) { hello_ = std::move(hello); }

  Status start() {
    static const lws_protocols kProtocols[] = {
        {protocol::kWebSocketProtocol, &WsLink::callback, 0, 64 * 1024, 0, nullptr, 0},
        {nullptr, nullptr, 0, 0, 0, nullptr, 0}};
    lws_set_log_level(LLL_ERR, nullptr);
    lws_context_creation_info info;
    std::memset(&info, 0, sizeof info);
    info.port = CONTEXT_PORT_NO_LISTEN;
    info.protocols = kProtocols;
    info.user = this;
    context_ = lws_create_context(&info);
    if (context_ == nullptr)
      return Status::error(ErrorCode::kInternal, "lws_create_context failed");
    running_ = true;
    thread_ = std::thread([this] {
      connect();
      while (running_)
        if (lws_service(context_, 0) < 0) break;
    });
    return ok_status();
  }

  // Queues a message; false when not connected (the message is dropped, never backlogged).
  bool send(Bytes bytes) {
    {
      std::lock_guard lock(mutex_);
      if (!connected_) return false;
      if (out_.size() >= 64) out_.pop_front();
      out_.push_back(std::move(bytes));
    }
    lws_cancel_service(context_);
    return true;
  }

  std::optional<Bytes> receive(int timeout_ms) {
    std::unique_lock lock(mutex_);
    if (!cv_.wait_for(lock, std::chrono::milliseconds(timeout_ms), [&] { return !in_.empty(); }))
      return std::nullopt;
    Bytes b = std::move(in_.front().second);
    read_from_ = in_.front().first;
    in_.pop_front();
    return b;
  }

  bool wait_connected(int timeout_ms) {
    std::unique_lock lock(mutex_);
    return cv_.wait_for(lock, std::chrono::milliseconds(timeout_ms), [&] { return connected_; });
  }

  int connections() const {
    std::lock_guard lock(mutex_);
    return connections_;
  }

  // Drops the connection the last message received came on and connects again at once (the
  // service asked: a drain); the hello reopens the session wherever the new connection lands.
  // Nothing happens when that connection is gone already (the service closed it, and a new one
  // may be up): a Close is about the connection it came on only.
  void reconnect_now() {
    {
      std::lock_guard lock(mutex_);
      reconnect_of_ = read_from_;
    }
    lws_cancel_service(context_);
  }

 private:
  struct Retry {
    lws_sorted_usec_list_t sul;  // first: the callback gets a pointer to it
    WsLink* link;
  };

  void connect() {
    lws_client_connect_info i;
    std::memset(&i, 0, sizeof i);
    i.context = context_;
    i.address = host_.c_str();
    i.port = port_;
    i.path = path_.c_str();
    i.host = host_.c_str();
    i.origin = host_.c_str();
    i.protocol = protocol::kWebSocketProtocol;
    i.pwsi = &wsi_;
    if (lws_client_connect_via_info(&i) == nullptr) schedule_retry(reconnect_ms_);
  }

  void schedule_retry(int delay_ms) {
    retry_.link = this;
    lws_sul_schedule(
        context_, 0, &retry_.sul,
        [](lws_sorted_usec_list_t* sul) { reinterpret_cast<Retry*>(sul)->link->connect(); },
        static_cast<lws_usec_t>(delay_ms) * 1000);
  }

  static int callback(lws* wsi, lws_callback_reasons reason, void*, void* in, size_t len) {
    auto* self = static_cast<WsLink*>(lws_context_user(lws_get_context(wsi)));
    if (self == nullptr) return 0;
    switch (reason) {
      case LWS_CALLBACK_CLIENT_ESTABLISHED: {
        std::lock_guard lock(self->mutex_);
        self->connected_ = true;
        ++self->connections_;
        self->established_ = std::chrono::steady_clock::now();
        self->out_.clear();
        if (self->hello_) self->out_.push_back(self->hello_());
        self->cv_.notify_all();
        lws_callback_on_writable(wsi);
        return 0;
      }
      case LWS_CALLBACK_CLIENT_RECEIVE: {
        const auto* bytes = static_cast<const uint8_t*>(in);
        self->rx_.insert(self->rx_.end(), bytes, bytes + len);
        if (!lws_is_final_fragment(wsi) || lws_remaining_packet_payload(wsi) > 0) return 0;
        std::lock_guard lock(self->mutex_);
        if (self->in_.size() >= 256) self->in_.pop_front();  // a reader that fell behind
        self->in_.emplace_back(self->connections_, std::move(self->rx_));
        self->rx_.clear();
        self->cv_.notify_all();
        return 0;
      }
      case LWS_CALLBACK_CLIENT_WRITEABLE: {
        Bytes b;
        bool more = false;
        {
          std::lock_guard lock(self->mutex_);
          if (self->out_.empty()) return 0;
          b = std::move(self->out_.front());
          self->out_.pop_front();
          more = !self->out_.empty();
        }
        Bytes& frame = self->tx_;  // reused: no allocation a message
        frame.resize(LWS_PRE + b.size());
        std::memcpy(frame.data() + LWS_PRE, b.data(), b.size());
        if (lws_write(wsi, frame.data() + LWS_PRE, b.size(), LWS_WRITE_BINARY) <
            static_cast<int>(b.size()))
          return -1;
        if (more) lws_callback_on_writable(wsi);
        return 0;
      }
      case LWS_CALLBACK_CLIENT_CONNECTION_ERROR:
      case LWS_CALLBACK_CLIENT_CLOSED: {
        {
          std::lock_guard lock(self->mutex_);
          self->connected_ = false;
          self->wsi_ = nullptr;
          self->rx_.clear();
        }
        // A connection that lasted (a second or more) and dropped, or that the service asked
        // to move, is tried again at once (a balancer sends it to a live instance); after that,
        // and after a connection that failed or did not last, 50 ms doubling to reconnect_ms.
        const bool lasted =
            reason == LWS_CALLBACK_CLIENT_CLOSED &&
            std::chrono::steady_clock::now() - self->established_ >= std::chrono::seconds(1);
        if (lasted) self->failures_ = 0;
        const bool prompt = std::exchange(self->prompt_retry_, false) || lasted;
        const int delay_ms =
            prompt && self->failures_ == 0
                ? 0
                : std::min(self->reconnect_ms_, 50 << std::min(self->failures_, 10));
        ++self->failures_;
        if (self->running_) self->schedule_retry(delay_ms);
        return 0;
      }
      case LWS_CALLBACK_EVENT_WAIT_CANCELLED: {
        std::lock_guard lock(self->mutex_);
        const int drop = std::exchange(self->reconnect_of_, 0);
        if (drop != 0 && drop == self->connections_ && self->connected_ && self->wsi_ != nullptr) {
          self->connected_ = false;  // frames sent until the new connection are not queued
          self->prompt_retry_ = true;
          lws_set_timeout(self->wsi_, PENDING_TIMEOUT_CLOSE_SEND, LWS_TO_KILL_ASYNC);
          return 0;
        }
        if (self->connected_ && self->wsi_ != nullptr && !self->out_.empty())
          lws_callback_on_writable(self->wsi_);
        return 0;
      }
      default:
        return 0;
    }
  }

  std::string host_;
  int port_;
  std::string path_;
  int reconnect_ms_;
  std::function<Bytes()> hello_;
  lws_context* context_ = nullptr;
  lws* wsi_ = nullptr;
  Retry retry_{};
  std::atomic<bool> running_{false};
  bool prompt_retry_ = false;  // asked to move: retry at once; I/O thread only
  int failures_ = 0;           // tries since a connection last lasted; I/O thread only
  std::chrono::steady_clock::time_point established_{};
  std::thread thread_;
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  bool connected_ = false;
  int connections_ = 0;  // connections made; a message is tagged with its connection's number
  std::deque<Bytes> out_;
  std::deque<std::pair<int, Bytes>> in_;
  int read_from_ = 0;     // the connection of the message receive() returned last
  int reconnect_of_ = 0;  // reconnect_now() asked to drop this connection; 0: none
  Bytes rx_, tx_;         // I/O thread only
};

// "ws://host:port/path" -> parts.
Status parse_url(const std::string& url, std::string* host, int* port, std::string* path) {
  std::string rest = url.substr(5);
  const auto slash = rest.find('/');
  *path = slash == std::string::npos ? "/" : rest.substr(slash);
  rest = rest.substr(0, slash);
  const auto colon = rest.rfind(':');
  *host = colon == std::string::npos ? rest : rest.substr(0, colon);
  *port = colon == std::string::npos ? 80 : parse_port(std::string_view(rest).substr(colon + 1));
  if (host->empty() || *port <= 0)
    return Status::error(ErrorCode::kInvalidArgument, cat("'", url, "': expected ws://HOST:PORT"));
  return ok_status();
}

std::optional<protocol::Message> decode(const std::optional<Bytes>& b) {
  if (!b) return std::nullopt;
  Result<protocol::Message> m = protocol::decode(*b);
  if (!m.ok()) return std::nullopt;
  return std::move(m).value();
}

class WsClient final : public Client {
 public:
  explicit WsClient(const ClientOptions& o) : options_(o) {}

  Status start() {
    std::string host, path;
    int port = 0;
    FUSION_RETURN_IF_ERROR(parse_url(options_.endpoint, &host, &port, &path));
    // The session id goes in the URL, so a balancer can send every connection of a session to
    // the same instance (deploy/haproxy: a consistent hash of it).
    if (options_.session.empty()) options_.session = new_session_id();
    path += cat(path.find('?') == std::string::npos ? "?" : "&", "session=", options_.session);
    link_ = std::make_unique<WsLink>(host, port, path, options_.reconnect_ms);
    link_->set_hello([this] {
      // After the first ack: the id the service gave, to resume it.
      std::lock_guard lock(session_mutex_);
      return protocol::encode(session_open(options_, session_));
    });
    session_ = options_.session;
    FUSION_RETURN_IF_ERROR(link_->start());
    FUSION_ASSIGN_OR_RETURN(const std::string given, await_open(options_, [this](int ms) {
                              return decode(link_->receive(ms));
                            }));
    std::lock_guard lock(session_mutex_);
    if (!given.empty()) session_ = given;
    return ok_status();
  }

  Status send(const protocol::TrackerFrame& frame) override {
    return send_message(protocol::encode(frame));
  }
  Status act(const std::string& name, float delay_s) override {
    return send_message(protocol::encode(protocol::Action{name, delay_s}));
  }
  Status send_message(std::vector<uint8_t> bytes) {
    if (!link_->send(std::move(bytes)))
      return Status::error(ErrorCode::kResourceExhausted, "not connected (reconnecting)");
    return ok_status();
  }

  std::optional<protocol::Message> receive(int timeout_ms) override {
    return receive_within(
        timeout_ms, [this](int ms) { return decode(link_->receive(ms)); },
        [this] {
          if (!reopen_due_()) return;
          ++reopened_;
          link_->send(protocol::encode(session_open(options_, session())));
        },
        [this] { link_->reconnect_now(); });
  }

  const std::string& session() const override {
    std::lock_guard lock(session_mutex_);
    return session_;
  }
  int reopened() const override { return reopened_ + std::max(0, link_->connections() - 1); }

 private:
  ClientOptions options_;
  mutable std::mutex session_mutex_;
  std::string session_;
  int reopened_ = 0;
  OnceWithin reopen_due_{100};
  std::unique_ptr<WsLink> link_;
};

class WsSubscriber final : public Subscriber {
 public:
  Status start(const std::string& endpoint, const std::vector<std::string>& sessions) {
    std::string host, path;
    int port = 0;
    FUSION_RETURN_IF_ERROR(parse_url(endpoint, &host, &port, &path));
    link_ = std::make_unique<WsLink>(host, port, path, 500);
    link_->set_hello([sessions] { return protocol::encode(protocol::Subscribe{sessions}); });
    FUSION_RETURN_IF_ERROR(link_->start());
    if (!link_->wait_connected(5000))
      return Status::error(ErrorCode::kIoError, cat(endpoint, ": cannot connect"));
    return ok_status();
  }

  std::optional<protocol::PoseFrame> receive(int timeout_ms) override {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    while (std::chrono::steady_clock::now() < deadline) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
          deadline - std::chrono::steady_clock::now());
      std::optional<protocol::Message> m = decode(link_->receive(static_cast<int>(left.count())));
      if (!m) return std::nullopt;
      if (auto* pose = std::get_if<protocol::PoseFrame>(&*m)) return std::move(*pose);
    }
    return std::nullopt;
  }

 private:
  std::unique_ptr<WsLink> link_;
};

}  // namespace

Result<std::unique_ptr<Client>> connect_ws(const ClientOptions& options) {
  auto c = std::make_unique<WsClient>(options);
  FUSION_RETURN_IF_ERROR(c->start());
  return std::unique_ptr<Client>(std::move(c));
}

Result<std::unique_ptr<Subscriber>> subscribe_ws(const std::string& endpoint,
                                                 const std::vector<std::string>& sessions) {
  auto s = std::make_unique<WsSubscriber>();
  FUSION_RETURN_IF_ERROR(s->start(endpoint, sessions));
  return std::unique_ptr<Subscriber>(std::move(s));
}

}  // namespace fusion::client
