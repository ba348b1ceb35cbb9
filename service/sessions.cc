#include "service/sessions.h"

#include <algorithm>

#include "core/log.h"
#include "core/strings.h"

namespace fusion::service {
namespace {

// The wire's part flags are the solver's, every one of them (the solver does not see the
// protocol; this is where the two meet).
static_assert(static_cast<uint32_t>(protocol::kHead) == stream::kPartHead);
static_assert(static_cast<uint32_t>(protocol::kLeftWrist) == stream::kPartLeftWrist);
static_assert(static_cast<uint32_t>(protocol::kRightWrist) == stream::kPartRightWrist);
static_assert(static_cast<uint32_t>(protocol::kLeftFingertips) == stream::kPartLeftFingertips);
static_assert(static_cast<uint32_t>(protocol::kRightFingertips) == stream::kPartRightFingertips);
static_assert(static_cast<uint32_t>(protocol::kLeftHandJoints) == stream::kPartLeftHandJoints);
static_assert(static_cast<uint32_t>(protocol::kRightHandJoints) == stream::kPartRightHandJoints);
static_assert(protocol::kNumOpenXrJoints == stream::kNumXrHandJoints);

constexpr size_t kMaxIdLength = 32;

}  // namespace

std::string session_id(const std::string& raw) {
  const bool plain =
      !raw.empty() && raw.size() <= kMaxIdLength && std::all_of(raw.begin(), raw.end(), [](char c) {
        return std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-';
      });
  if (plain) return raw;
  static const char* kHex = "0123456789abcdef";
  std::string out = "zmq-";
  for (size_t i = 0; i < raw.size() && out.size() + 2 <= kMaxIdLength; ++i) {
    const auto b = static_cast<unsigned char>(raw[i]);
    out += kHex[b >> 4];
    out += kHex[b & 15];
  }
  return out;
}

protocol::WireError wire_error(const Status& status) {
  switch (status.code()) {
    case ErrorCode::kFailedPrecondition:
      return protocol::WireError::kUnauthorized;
    case ErrorCode::kNotFound:
      return protocol::WireError::kNoSession;
    case ErrorCode::kResourceExhausted:
      return protocol::WireError::kOverloaded;
    case ErrorCode::kInvalidArgument:
    case ErrorCode::kParseError:
    case ErrorCode::kOutOfRange:
      return protocol::WireError::kBadMessage;
    default:
      return protocol::WireError::kInternal;
  }
}

stream::TrackerInput to_input(const protocol::TrackerFrame& f) {
  stream::TrackerInput in;
  in.time_us = static_cast<int64_t>(f.timestamp_us);
  in.display_time_us = static_cast<int64_t>(f.predicted_display_time_us);
  in.parts = f.valid;
  in.view_position = f.head.position;
  in.view_orientation = f.head.orientation;
  in.wrist_position = {f.left_wrist.position, f.right_wrist.position};
  in.wrist_orientation = {f.left_wrist.orientation, f.right_wrist.orientation};
  in.fingertips = f.fingertips;
  for (int j = 0; j < protocol::kNumOpenXrJoints; ++j) {
    in.hand_positions[0][j] = f.left_hand[j].position;
    in.hand_orientations[0][j] = f.left_hand[j].orientation;
    in.hand_positions[1][j] = f.right_hand[j].position;
    in.hand_orientations[1][j] = f.right_hand[j].orientation;
  }
  return in;
}

protocol::TrackerFrame to_frame(const stream::TrackerInput& in, uint32_t sequence) {
  protocol::TrackerFrame f;
  f.timestamp_us = static_cast<uint64_t>(in.time_us);
  f.predicted_display_time_us = static_cast<uint64_t>(std::max<int64_t>(0, in.display_time_us));
  f.sequence = sequence;
  f.valid = in.parts;
  f.head = {in.view_position, in.view_orientation};
  f.left_wrist = {in.wrist_position[0], in.wrist_orientation[0]};
  f.right_wrist = {in.wrist_position[1], in.wrist_orientation[1]};
  f.fingertips = in.fingertips;
  for (int j = 0; j < protocol::kNumOpenXrJoints; ++j) {
    f.left_hand[j] = {in.hand_positions[0][j], in.hand_orientations[0][j]};
    f.right_hand[j] = {in.hand_positions[1][j], in.hand_orientations[1][j]};
  }
  return f;
}

static_assert(protocol::kNumSmplxJoints == body::kNumJoints);

protocol::PoseFrame to_pose_frame(const std::string& session, const protocol::TrackerFrame& f,
                                  const stream::BodyFrame& b, int64_t received_us) {
  protocol::PoseFrame p;
  p.session = session;
  p.timestamp_us = f.timestamp_us;
  p.sequence = f.sequence;
  p.translation = b.pose.translation;
  protocol::set_joint_axis_angles(b.pose.axis_angle, &p);
  p.joints.assign(b.keypoints.begin(), b.keypoints.end());
  p.targets.assign(b.targets.begin(), b.targets.end());
  p.timings.received_us = static_cast<uint64_t>(received_us);
  p.timings.correct_us = static_cast<uint32_t>(b.timings.correct_us);
  p.timings.window_age_us = static_cast<uint32_t>(std::max<int64_t>(0, b.timings.window_age_us));
  p.timings.solve_us = static_cast<uint32_t>(b.timings.solve_us);
  p.timings.steps = static_cast<uint32_t>(b.timings.steps);
  p.body_height_m = b.body_height_m;
  p.display_time_us = static_cast<uint64_t>(b.display_time_us);
  return p;
}

SessionManager::SessionManager(const stream::StreamModel& model, const ServeParams& params,
                               Metrics* metrics)
    : model_(model), params_(params), metrics_(metrics) {}

Result<std::string> SessionManager::open(const std::string& requested,
                                         const protocol::SessionOpen& m, Transport transport,
                                         int64_t now_us) {
  if (!params_.token.empty() && m.token != params_.token) {
    metrics_->rejected++;
    return Status::error(
        ErrorCode::kFailedPrecondition,
        m.token.empty() ? "this service needs a token (SessionOpen.token)" : "wrong token");
  }
  std::lock_guard lock(mutex_);
  std::string id = requested.empty() ? "" : session_id(requested);
  if (id.empty()) {
    do {
      id = cat(transport == Transport::kWebSocket ? "ws-" : "s-", next_id_++);
    } while (sessions_.count(id));
  }
  if (auto it = sessions_.find(id); it != sessions_.end()) {
    SessionEntry& e = *it->second;
    e.client_name = m.client_name;
    e.inputs = m.inputs;
    e.transport = transport;
    metrics_->sessions_opened++;
    log::info("sessions", "resumed '", id, "' (", m.client_name, ")");
    return id;
  }
  if (static_cast<int>(sessions_.size()) >= params_.max_sessions) {
    metrics_->rejected++;
    return Status::error(ErrorCode::kResourceExhausted,
                         cat("the service is full: ", params_.max_sessions,
                             params_.max_sessions == 1 ? " session" : " sessions",
                             " open, the most --max-sessions allows"));
  }
  auto e = std::make_shared<SessionEntry>();
  e->id = id;
  e->client_name = m.client_name;
  e->inputs = m.inputs;
  e->transport = transport;
  e->session = std::make_unique<stream::Session>(model_, m.body_height_m,
                                                 std::hash<std::string>{}(id) ^ next_id_++);
  e->tokens = std::max(10.0, params_.max_frame_rate_hz / 10);
  e->refilled_us = now_us;
  sessions_[id] = e;
  metrics_->sessions = static_cast<int64_t>(sessions_.size());
  metrics_->sessions_opened++;
  log::info("sessions", "opened '", id, "' for '", m.client_name, "' over ",
            transport == Transport::kZmq ? "ZeroMQ" : "WebSocket", " (", sessions_.size(), "/",
            params_.max_sessions, ")");
  return id;
}

Result<std::shared_ptr<SessionEntry>> SessionManager::find_locked(const std::string& id) const {
  const auto it = sessions_.find(id);
  if (it == sessions_.end())
    return Status::error(ErrorCode::kNotFound,
                         cat("session '", id, "' is not open: send SessionOpen first"));
  return it->second;
}

void SessionManager::set_plans(std::vector<dno::ContactPlan> plans) {
  std::lock_guard lock(mutex_);
  for (dno::ContactPlan& p : plans) plans_[p.name] = std::move(p);
}

Status SessionManager::act(const std::string& id, const protocol::Action& action) {
  std::shared_ptr<SessionEntry> e;
  const dno::ContactPlan* plan = nullptr;
  {
    std::lock_guard lock(mutex_);
    FUSION_ASSIGN_OR_RETURN(e, find_locked(id));
    const auto p = plans_.find(action.name);
    if (p == plans_.end()) {
      std::vector<std::string> names;
      for (const auto& [name, unused] : plans_) names.push_back(name);
      return Status::error(
          ErrorCode::kInvalidArgument,
          names.empty() ? cat("no action '", action.name, "': this service has no contact plans")
                        : cat("no action '", action.name, "' (did you mean ",
                              closest_names(action.name, names), "?)"));
    }
    plan = &p->second;
  }
  const int64_t now = e->session->newest_time_us();
  if (now < 0)
    return Status::error(ErrorCode::kOutOfRange,
                         cat("session '", id, "': send tracker frames before an action"));
  const body::BodyModel& body = model_.body();
  const int64_t start = now + static_cast<int64_t>(action.delay_s * 1e6);
  std::vector<stream::TimedContact> contacts;
  for (const dno::PlannedContact& c : plan->contacts)
    contacts.push_back({body.find_site(c.a), body.find_site(c.b),
                        start + static_cast<int64_t>(c.start_s * 1e6),
                        start + static_cast<int64_t>(c.end_s * 1e6)});
  e->session->act(std::move(contacts));
  log::info("sessions", "'", id, "' acts out '", action.name, "' in ", action.delay_s, " s");
  return ok_status();
}

Result<protocol::PoseFrame> SessionManager::frame(const std::string& id,
                                                  const protocol::TrackerFrame& f, int64_t now_us) {
  std::shared_ptr<SessionEntry> e;
  {
    std::lock_guard lock(mutex_);
    FUSION_ASSIGN_OR_RETURN(e, find_locked(id));
    const double capacity = std::max(10.0, params_.max_frame_rate_hz / 10);
    e->tokens =
        std::min(capacity, e->tokens + params_.max_frame_rate_hz *
                                           static_cast<double>(now_us - e->refilled_us) * 1e-6);
    e->refilled_us = now_us;
    if (e->tokens < 1) {
      metrics_->dropped_rate++;
      return Status::error(
          ErrorCode::kResourceExhausted,
          cat("frames faster than ", params_.max_frame_rate_hz, " Hz: this one was dropped"));
    }
    e->tokens -= 1;
  }
  metrics_->frames_in++;
  if (const int64_t newest = e->session->newest_time_us();
      static_cast<int64_t>(f.timestamp_us) <= newest) {
    metrics_->dropped_stale++;
    return Status::error(ErrorCode::kOutOfRange, cat("TrackerFrame.timestamp_us ", f.timestamp_us,
                                                     " is not after the session's newest (", newest,
                                                     "): frame ", f.sequence, " ignored"));
  }
  const stream::BodyFrame body = e->session->observe(to_input(f), now_us);
  metrics_->correction.observe_us(body.timings.correct_us);
  return to_pose_frame(id, f, body, now_us);
}

bool SessionManager::close(const std::string& id) {
  std::lock_guard lock(mutex_);
  const bool erased = sessions_.erase(id) > 0;
  metrics_->sessions = static_cast<int64_t>(sessions_.size());
  if (erased) log::info("sessions", "closed '", id, "'");
  return erased;
}

size_t SessionManager::drain() {
  std::lock_guard lock(mutex_);
  draining_ = true;
  const size_t n = sessions_.size();
  sessions_.clear();
  metrics_->sessions = 0;
  log::info("sessions", "draining: ", n, n == 1 ? " session" : " sessions",
            " closed, their clients told to reconnect");
  return n;
}

bool SessionManager::should_tell(const std::string& id, int64_t now_us) {
  std::lock_guard lock(mutex_);
  auto [it, fresh] = told_us_.try_emplace(id, now_us);
  if (fresh) return true;
  if (now_us - it->second < 1'000'000) return false;
  it->second = now_us;
  return true;
}

std::vector<std::string> SessionManager::expire(int64_t now_us) {
  std::lock_guard lock(mutex_);
  std::vector<std::string> gone;
  const auto idle_us = static_cast<int64_t>(params_.idle_timeout_s * 1e6);
  for (auto it = sessions_.begin(); it != sessions_.end();) {
    const int64_t last = std::max(it->second->session->last_input_us(), it->second->refilled_us);
    if (now_us - last > idle_us) {
      log::info("sessions", "'", it->first, "' idle for ", params_.idle_timeout_s, " s: closed");
      gone.push_back(it->first);
      it = sessions_.erase(it);
      metrics_->sessions_expired++;
    } else {
      ++it;
    }
  }
  metrics_->sessions = static_cast<int64_t>(sessions_.size());
  return gone;
}

std::vector<std::shared_ptr<SessionEntry>> SessionManager::due() const {
  std::lock_guard lock(mutex_);
  std::vector<std::shared_ptr<SessionEntry>> out;
  for (const auto& [id, e] : sessions_)
    if (e->session->due()) out.push_back(e);
  return out;
}

protocol::SessionList SessionManager::list() const {
  std::lock_guard lock(mutex_);
  protocol::SessionList l;
  for (const auto& [id, e] : sessions_)
    l.sessions.push_back({id, e->client_name, e->inputs,
                          static_cast<uint64_t>(e->session->frames_observed()),
                          e->session->body_height_m(), e->session->height_estimated()});
  return l;
}

std::string SessionManager::render_metrics() const {
  std::lock_guard lock(mutex_);
  std::string out =
      "# HELP fusion_session_body_height_meters The body height a session answers at, given at "
      "SessionOpen or estimated from its tracking.\n"
      "# TYPE fusion_session_body_height_meters gauge\n";
  for (const auto& [id, e] : sessions_)
    out += cat("fusion_session_body_height_meters{session=\"", id, "\",estimated=\"",
               e->session->height_estimated() ? "true" : "false", "\"} ",
               e->session->body_height_m(), "\n");
  return out;
}

size_t SessionManager::size() const {
  std::lock_guard lock(mutex_);
  return sessions_.size();
}

}  // namespace fusion::service
