#include "service/ws_transport.h"

#include <libwebsockets.h>

#include <array>
#include <cstring>
#include <map>
#include <vector>

#include "core/clock.h"
#include "core/log.h"
#include "core/strings.h"
#include "protocol/codec.h"
#include "service/body_mesh.h"
#include "service/scheduler.h"

namespace fusion::service {

struct WsTransport::Connection {
  lws* wsi = nullptr;
  Peer peer{Transport::kWebSocket, "", false, false, {}};  // its session, what it watches
  std::vector<uint8_t> rx;                                 // a message arriving in fragments
  bool discarding = false;                                 // the rest of an oversized message
  std::deque<Buffer> replies;            // answers to this connection's own messages
  std::map<std::string, Buffer> latest;  // newest watched pose per session
  std::vector<uint8_t> tx;               // the message being written (reused: no allocation)
  bool closing = false;                  // a drain: close once the replies are out
};

namespace {

constexpr size_t kMaxReplies = 32;

struct WsData {
  WsTransport::Connection* connection;
};
struct HttpData {
  std::string* body;
};

WsTransport* transport_of(lws* wsi) {
  return static_cast<WsTransport*>(lws_context_user(lws_get_context(wsi)));
}

// One binary message; `scratch` (the connection's, reused) holds it behind lws's LWS_PRE bytes.
bool write_message(lws* wsi, const uint8_t* data, size_t size, std::vector<uint8_t>* scratch) {
  scratch->resize(LWS_PRE + size);
  std::memcpy(scratch->data() + LWS_PRE, data, size);
  return lws_write(wsi, scratch->data() + LWS_PRE, size, LWS_WRITE_BINARY) ==
         static_cast<int>(size);
}

std::string header(lws* wsi, lws_token_indexes token) {
  const int n = lws_hdr_total_length(wsi, token);
  if (n <= 0) return {};
  std::string s(static_cast<size_t>(n) + 1, '\0');
  lws_hdr_copy(wsi, s.data(), n + 1, token);
  s.resize(static_cast<size_t>(n));
  return s;
}

// "http://host:port/..." -> "host".
std::string origin_host(const std::string& origin) {
  std::string s = origin;
  if (const auto p = s.find("://"); p != std::string::npos) s = s.substr(p + 3);
  if (const auto p = s.find('/'); p != std::string::npos) s = s.substr(0, p);
  if (!s.empty() && s.front() == '[') return s.substr(1, s.find(']') - 1);
  if (const auto p = s.rfind(':'); p != std::string::npos) s = s.substr(0, p);
  return s;
}

}  // namespace

constexpr const char* kCallbackPaths[] = {"/metrics", "/body", "/ready", "/live"};

struct WsTransport::Mounts {
  std::array<lws_http_mount, std::size(kCallbackPaths)> callbacks;
  lws_http_mount files;
};

struct WsTransport::Callbacks {
  static int ws(lws* wsi, lws_callback_reasons reason, void* user, void* in, size_t len);
  static int metrics(lws* wsi, lws_callback_reasons reason, void* user, void* in, size_t len);
};

WsTransport::WsTransport(const ServeParams& params, SessionManager* sessions, Metrics* metrics,
                         const Fanout* fanout, const Health* health)
    : params_(params),
      sessions_(sessions),
      metrics_(metrics),
      fanout_(fanout),
      health_(health),
      dispatcher_(params, sessions, metrics, fanout),
      body_(body_mesh_json(sessions->model().answer_body())) {}

WsTransport::~WsTransport() { stop(); }

Status WsTransport::start() {
  const auto colon = params_.http.rfind(':');
  if (colon == std::string::npos)
    return Status::error(ErrorCode::kInvalidArgument,
                         cat("--http '", params_.http, "': expected HOST:PORT"));
  host_ = params_.http.substr(0, colon);
  const int port = parse_port(std::string_view(params_.http).substr(colon + 1));
  if (port < 0)
    return Status::error(
        ErrorCode::kInvalidArgument,
        cat("--http '", params_.http, "': the port is not a number in [0, 65535]"));

  static const lws_protocols kProtocols[] = {
      {"http", lws_callback_http_dummy, 0, 0, 0, nullptr, 0},
      {"fusion-metrics", &Callbacks::metrics, sizeof(HttpData), 0, 0, nullptr, 0},
      {protocol::kWebSocketProtocol, &Callbacks::ws, sizeof(WsData), static_cast<size_t>(64 * 1024),
       0, nullptr, 0},
      {nullptr, nullptr, 0, 0, 0, nullptr, 0}};
  static const lws_protocol_vhost_options kMime[] = {
      {&kMime[1], nullptr, ".mjs", "text/javascript"},
      {&kMime[2], nullptr, ".wasm", "application/wasm"},
      {&kMime[3], nullptr, ".glb", "model/gltf-binary"},
      {nullptr, nullptr, ".fsnrec", "application/octet-stream"}};
  // /metrics, /body, /ready and /live: one callback, which tells them apart by the path; a
  // chain of mounts, the viewer's files last (the mount for "/").
  mounts_ = std::make_unique<Mounts>();
  const lws_http_mount* next = nullptr;
  for (size_t i = 0; i < std::size(kCallbackPaths); ++i) {
    lws_http_mount& m = mounts_->callbacks[i];
    std::memset(&m, 0, sizeof m);
    m.mountpoint = kCallbackPaths[i];
    m.mountpoint_len = static_cast<unsigned char>(std::strlen(kCallbackPaths[i]));
    m.protocol = "fusion-metrics";
    m.origin_protocol = LWSMPRO_CALLBACK;
    m.mount_next = next;
    next = &m;
  }
  lws_http_mount& files_mount = mounts_->files;
  std::memset(&files_mount, 0, sizeof files_mount);
  files_mount.mount_next = next;
  files_mount.mountpoint = "/";
  files_mount.mountpoint_len = 1;
  files_mount.origin = params_.web_root.c_str();
  files_mount.def = "index.html";
  files_mount.origin_protocol = LWSMPRO_FILE;
  files_mount.extra_mimetypes = kMime;

  lws_set_log_level(LLL_ERR, nullptr);
  lws_context_creation_info info;
  std::memset(&info, 0, sizeof info);
  info.options = LWS_SERVER_OPTION_EXPLICIT_VHOSTS |
                 LWS_SERVER_OPTION_HTTP_HEADERS_SECURITY_BEST_PRACTICES_ENFORCE;
  info.user = this;
  context_ = lws_create_context(&info);
  if (context_ == nullptr) return Status::error(ErrorCode::kInternal, "lws_create_context failed");
  info.port = port;
  info.iface = host_ == "0.0.0.0" || host_.empty() ? nullptr : host_.c_str();
  info.protocols = kProtocols;
  info.mounts = params_.web_root.empty() ? next : &files_mount;
  info.vhost_name = "fusion";
  lws_vhost* vhost = lws_create_vhost(context_, &info);
  if (vhost == nullptr) {
    lws_context_destroy(context_);
    context_ = nullptr;
    return Status::error(ErrorCode::kIoError, cat("WebSocket/HTTP: cannot listen on ", params_.http,
                                                  " (port taken, or no such address)"));
  }
  port_ = lws_get_vhost_listen_port(vhost);
  running_ = true;
  thread_ = std::thread([this] {
    while (running_) {
      if (lws_service(context_, 0) < 0) break;
    }
  });
  log::info("ws", "WebSocket (", protocol::kWebSocketProtocol, "), viewer and /metrics on http://",
            host_, ":", port_, "/", params_.web_root.empty() ? " (no viewer files)" : "");
  return ok_status();
}

void WsTransport::stop() {
  if (!running_.exchange(false)) return;
  lws_cancel_service(context_);
  if (thread_.joinable()) thread_.join();
  lws_context_destroy(context_);  // closes every connection (their CLOSED callbacks run here)
  context_ = nullptr;
}

void WsTransport::publish(const std::string& session, const PublishedPose& pose) {
  {
    std::lock_guard lock(mutex_);
    if (inbox_.size() >= 1024) inbox_.pop_front();
    inbox_.emplace_back(session, pose.bytes);
  }
  if (context_ != nullptr) lws_cancel_service(context_);
}

void WsTransport::tell_reconnect() {
  tell_reconnect_ = true;
  if (context_ != nullptr) lws_cancel_service(context_);
}

void WsTransport::drain_inbox() {
  if (tell_reconnect_.exchange(false)) {
    const Buffer close = shared(protocol::encode(reconnect_close()));
    for (Connection* c : connections_) {
      if (!c->peer.told) enqueue(c, close);
      c->peer.told = true;
      c->closing = true;  // closed once the Close is out, so the drain need not wait for it
      lws_callback_on_writable(c->wsi);
    }
  }
  std::deque<std::pair<std::string, Buffer>> items;
  {
    std::lock_guard lock(mutex_);
    items.swap(inbox_);
  }
  for (auto& [session, pose] : items) {
    for (Connection* c : connections_) {
      if (!c->peer.watching || (!c->peer.watched.empty() && !c->peer.watched.count(session)))
        continue;
      c->latest[session] = pose;
      lws_callback_on_writable(c->wsi);
    }
  }
  send_session_lists();
}

void WsTransport::send_session_lists() {
  const int64_t t = steady_now_us();
  if (t - last_list_check_us_ < 250'000) return;
  last_list_check_us_ = t;
  const Buffer list = shared(protocol::encode(sessions_->list()));
  // Frame counts change every frame; compare the ids only, through a list without counts.
  protocol::SessionList ids = sessions_->list();
  for (auto& s : ids.sessions) s.frames = 0;
  const std::vector<uint8_t> id_bytes = protocol::encode(ids);
  const std::string id_key(id_bytes.begin(), id_bytes.end());
  if (id_key == last_list_) return;
  last_list_ = id_key;
  for (Connection* c : connections_) {
    if (c->peer.watching) enqueue(c, list);
  }
}

bool WsTransport::origin_allowed(lws* wsi) const {
  const std::string origin = header(wsi, WSI_TOKEN_ORIGIN);
  if (origin.empty()) return true;  // not a browser
  const std::string host = origin_host(origin);
  if (host == "localhost" || host == "127.0.0.1" || host == "::1") return true;
  if (host == origin_host(header(wsi, WSI_TOKEN_HOST))) return true;  // pages this server served
  for (const std::string& allowed : params_.origins)
    if (origin == allowed) return true;
  return false;
}

void WsTransport::enqueue(Connection* c, Buffer bytes) {
  // One policy for a full queue: the oldest answer goes (a client that reads this slowly wants
  // the newest).
  if (c->replies.size() >= kMaxReplies) c->replies.pop_front();
  c->replies.push_back(std::move(bytes));
  lws_callback_on_writable(c->wsi);
}

void WsTransport::on_message(Connection* c, const std::vector<uint8_t>& bytes) {
  dispatcher_.handle(bytes, steady_now_us(), &c->peer, [&](const Buffer& b) { enqueue(c, b); });
  if (c->peer.told && !c->closing) {  // a drain began: close once its Close is out
    c->closing = true;
    lws_callback_on_writable(c->wsi);
  }
}

int WsTransport::Callbacks::ws(lws* wsi, lws_callback_reasons reason, void* user, void* in,
                               size_t len) {
  WsTransport* self = transport_of(wsi);
  auto* data = static_cast<WsData*>(user);
  switch (reason) {
    case LWS_CALLBACK_FILTER_PROTOCOL_CONNECTION:
      if (!self->origin_allowed(wsi)) {
        log::warning("ws", "connection from origin '", header(wsi, WSI_TOKEN_ORIGIN),
                     "' refused (allow it with \"origins\" in the config)");
        return 1;
      }
      // Draining: no new connections (a client told to move that comes back here backs off).
      if (self->sessions_->draining()) return 1;
      return 0;
    case LWS_CALLBACK_ESTABLISHED:
      data->connection = new Connection;
      data->connection->wsi = wsi;
      self->connections_.insert(data->connection);
      self->connected_ = static_cast<int>(self->connections_.size());
      return 0;
    case LWS_CALLBACK_CLOSED:
      if (data->connection != nullptr) {
        // The session (if any) stays open until it idles out, so a reconnect resumes it.
        self->connections_.erase(data->connection);
        self->connected_ = static_cast<int>(self->connections_.size());
        delete data->connection;
        data->connection = nullptr;
      }
      return 0;
    case LWS_CALLBACK_RECEIVE: {
      Connection* c = data->connection;
      const auto* bytes = static_cast<const uint8_t*>(in);
      const bool final = lws_is_final_fragment(wsi) && lws_remaining_packet_payload(wsi) == 0;
      if (!c->discarding &&
          c->rx.size() + len > static_cast<size_t>(self->params_.max_message_bytes)) {
        // Answered once, the rest of it skipped; the connection stays.
        self->metrics_->bad_messages++;
        c->rx.clear();
        c->discarding = true;
        const std::string text =
            cat("message over ", self->params_.max_message_bytes, " bytes: ignored");
        log::warning("ws", text);
        self->enqueue(c, shared(protocol::encode(
                             protocol::ErrorMessage{protocol::WireError::kBadMessage, text})));
      }
      if (c->discarding) {
        if (final) c->discarding = false;
        return 0;
      }
      c->rx.insert(c->rx.end(), bytes, bytes + len);
      if (!final) return 0;
      std::vector<uint8_t> message;
      message.swap(c->rx);
      self->on_message(c, message);
      return 0;
    }
    case LWS_CALLBACK_SERVER_WRITEABLE: {
      Connection* c = data->connection;
      if (c == nullptr) return 0;
      if (!c->replies.empty()) {
        const Buffer b = std::move(c->replies.front());
        c->replies.pop_front();
        if (!write_message(wsi, b->data(), b->size(), &c->tx)) return -1;
      } else if (c->closing) {
        lws_close_reason(wsi, LWS_CLOSE_STATUS_GOINGAWAY, nullptr, 0);
        return -1;  // told to reconnect elsewhere: this connection is done
      } else if (!c->latest.empty()) {
        const auto it = c->latest.begin();
        const Buffer b = it->second;
        c->latest.erase(it);
        if (!write_message(wsi, b->data(), b->size(), &c->tx)) return -1;
      }
      if (!c->replies.empty() || !c->latest.empty() || c->closing) lws_callback_on_writable(wsi);
      return 0;
    }
    case LWS_CALLBACK_EVENT_WAIT_CANCELLED:
      self->drain_inbox();
      return 0;
    default:
      return 0;
  }
}

int WsTransport::Callbacks::metrics(lws* wsi, lws_callback_reasons reason, void* user, void* in,
                                    size_t len) {
  auto* data = static_cast<HttpData*>(user);
  switch (reason) {
    case LWS_CALLBACK_HTTP: {
      WsTransport* self = transport_of(wsi);
      delete data->body;
      data->body = nullptr;
      char uri[64] = {};
      lws_hdr_copy(wsi, uri, sizeof uri, WSI_TOKEN_GET_URI);
      const std::string_view path(uri);
      const auto is = [&](std::string_view mount) { return path.rfind(mount, 0) == 0; };
      unsigned status = HTTP_STATUS_OK;
      const char* type = "text/plain; charset=utf-8";
      if (is("/body")) {
        if (self->body_.empty()) {
          if (lws_return_http_status(wsi, HTTP_STATUS_NOT_FOUND,
                                     "no SMPL-X body (fusion-serve --smplx)"))
            return -1;
          return lws_http_transaction_completed(wsi) ? -1 : 0;
        }
        type = "application/json";
        data->body = new std::string(self->body_);
      } else if (is("/ready") || is("/live")) {
        const HealthAnswer a = is("/ready") ? self->health_->ready(steady_now_us())
                                            : self->health_->live(steady_now_us());
        status = a.ok ? HTTP_STATUS_OK : HTTP_STATUS_SERVICE_UNAVAILABLE;
        data->body = new std::string(a.text + "\n");
      } else {
        type = "text/plain; version=0.0.4";
        data->body = new std::string(self->metrics_->render() + self->sessions_->render_metrics() +
                                     self->health_->render_metrics(steady_now_us()));
      }
      uint8_t buf[LWS_PRE + 512];
      uint8_t *start = buf + LWS_PRE, *p = start, *end = buf + sizeof buf - 1;
      if (lws_add_http_common_headers(wsi, status, type, data->body->size(), &p, end) ||
          lws_finalize_write_http_header(wsi, start, &p, end))
        return 1;
      lws_callback_on_writable(wsi);
      return 0;
    }
    case LWS_CALLBACK_HTTP_WRITEABLE: {
      if (data == nullptr || data->body == nullptr) break;
      std::vector<uint8_t> out(LWS_PRE + data->body->size());
      std::memcpy(out.data() + LWS_PRE, data->body->data(), data->body->size());
      const int n = lws_write(wsi, out.data() + LWS_PRE, data->body->size(), LWS_WRITE_HTTP_FINAL);
      delete data->body;
      data->body = nullptr;
      if (n < 0) return -1;
      return lws_http_transaction_completed(wsi) ? -1 : 0;
    }
    case LWS_CALLBACK_HTTP_DROP_PROTOCOL:
    case LWS_CALLBACK_CLOSED_HTTP:
      if (data != nullptr) {
        delete data->body;
        data->body = nullptr;
      }
      break;
    default:
      break;
  }
  return lws_callback_http_dummy(wsi, reason, user, in, len);
}

}  // namespace fusion::service
