#include "service/client/session_protocol.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <random>

#include "core/strings.h"

namespace fusion::client {
namespace {

using Clock = std::chrono::steady_clock;

int ms_until(Clock::time_point deadline) {
  return static_cast<int>(std::max<int64_t>(
      0, std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count()));
}

}  // namespace

protocol::SessionOpen session_open(const ClientOptions& options, const std::string& session) {
  protocol::SessionOpen open;
  open.client_name = options.client_name;
  open.token = options.token;
  open.body_height_m = options.body_height_m;
  open.inputs = options.inputs;
  open.session = session;
  return open;
}

Result<std::string> await_open(const ClientOptions& options, const Read& read) {
  const auto deadline = Clock::now() + std::chrono::milliseconds(options.open_timeout_ms);
  while (Clock::now() < deadline) {
    std::optional<protocol::Message> m = read(std::min(50, ms_until(deadline)));
    if (!m) continue;
    if (auto* list = std::get_if<protocol::SessionList>(&*m))
      return list->sessions.empty() ? std::string() : list->sessions.front().session;
    if (auto* e = std::get_if<protocol::ErrorMessage>(&*m))
      return Status::error(ErrorCode::kFailedPrecondition,
                           cat(options.endpoint, " refused the session: ", e->text));
  }
  return Status::error(ErrorCode::kIoError, cat(options.endpoint, ": no answer within ",
                                                options.open_timeout_ms, " ms"));
}

std::optional<protocol::Message> receive_within(int timeout_ms, const Read& read,
                                                const std::function<void()>& reopen,
                                                const std::function<void()>& move) {
  const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  do {
    std::optional<protocol::Message> m = read(ms_until(deadline));
    if (!m) return std::nullopt;
    if (std::holds_alternative<protocol::SessionList>(*m)) continue;  // an ack
    if (auto* e = std::get_if<protocol::ErrorMessage>(&*m);
        e != nullptr && e->code == protocol::WireError::kNoSession) {
      reopen();  // the service restarted and lost the session: open it again, silently
      continue;
    }
    if (auto* close = std::get_if<protocol::Close>(&*m); close != nullptr && close->reconnect) {
      move();  // the instance is going away: to another one, silently
      continue;
    }
    return m;
  } while (Clock::now() < deadline);
  return std::nullopt;
}

bool OnceWithin::operator()() {
  const auto now = Clock::now();
  if (last_ != Clock::time_point{} && now - last_ < std::chrono::milliseconds(ms_)) return false;
  last_ = now;
  return true;
}

std::string new_session_id() {
  std::random_device device;
  std::mt19937_64 bits((static_cast<uint64_t>(device()) << 32) ^ device() ^
                       static_cast<uint64_t>(Clock::now().time_since_epoch().count()));
  char id[19];
  std::snprintf(id, sizeof id, "c-%016llx", static_cast<unsigned long long>(bits()));
  return id;
}

}  // namespace fusion::client
