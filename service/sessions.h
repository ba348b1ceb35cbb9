// The open sessions: opening (token, limits, resumption by id), per-frame answers with rate
// limits, idle expiry, and the list viewers see. Thread-safe: transports call in from their
// threads while the scheduler ticks the due sessions; a session removed during a tick lives on
// until the tick lets go of it.
#pragma once

#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "core/status.h"
#include "dno/contact_plan.h"
#include "protocol/messages.h"
#include "service/metrics.h"
#include "service/params.h"
#include "stream/solver.h"

namespace fusion::service {

enum class Transport { kZmq, kWebSocket };

struct SessionEntry {
  std::string id;
  std::string client_name;
  uint32_t inputs = 0;
  Transport transport = Transport::kZmq;
  std::unique_ptr<stream::Session> session;
  // Token bucket of the frame-rate limit, under the manager's mutex.
  double tokens = 0;
  int64_t refilled_us = 0;
  int64_t stale_frames = 0;
};

class SessionManager {
 public:
  SessionManager(const stream::StreamModel& model, const ServeParams& params, Metrics* metrics);

  // Opens the session `id` (empty: one is assigned), or resumes it with its window when it is
  // open already. Returns the id. Fails with kFailedPrecondition on a wrong token and
  // kResourceExhausted at the session limit.
  Result<std::string> open(const std::string& id, const protocol::SessionOpen& message,
                           Transport transport, int64_t now_us);

  // The pose answering a tracker frame. kNotFound for a session that is not open;
  // kResourceExhausted when the frame exceeds the session's rate limit, kOutOfRange when its
  // timestamp is not after the session's newest (either way it is dropped).
  Result<protocol::PoseFrame> frame(const std::string& id, const protocol::TrackerFrame& frame,
                                    int64_t now_us);

  // The body of session `id` acts out the library plan `action.name` (see set_plans), from
  // action.delay_s after its newest tracker frame. kInvalidArgument for an unknown plan (naming
  // the closest), kNotFound for an unknown session, kOutOfRange before the session's first frame.
  Status act(const std::string& id, const protocol::Action& action);
  // The contact plans live actions can name (by plan name). Set before any session acts.
  void set_plans(std::vector<dno::ContactPlan> plans);

  bool close(const std::string& id);
  // The instance is going away: every session is closed and from now on each client that
  // speaks is told to reconnect elsewhere (see should_tell). Returns the sessions closed.
  size_t drain();
  bool draining() const { return draining_.load(); }
  // During a drain: whether `id`'s client should be sent Close{reconnect} now (at most once a
  // second each, so frames already in flight do not bounce it again).
  bool should_tell(const std::string& id, int64_t now_us);
  // Sessions with no frame for idle_timeout_s are closed; their ids.
  std::vector<std::string> expire(int64_t now_us);

  std::vector<std::shared_ptr<SessionEntry>> due() const;
  protocol::SessionList list() const;
  const stream::StreamModel& model() const { return model_; }
  // Per-session gauges in the Prometheus text format (each session's body height).
  std::string render_metrics() const;
  size_t size() const;

 private:
  // The open session `id`, or kNotFound; mutex_ held.
  Result<std::shared_ptr<SessionEntry>> find_locked(const std::string& id) const;

  const stream::StreamModel& model_;
  const ServeParams& params_;
  Metrics* metrics_;
  mutable std::mutex mutex_;
  std::map<std::string, std::shared_ptr<SessionEntry>> sessions_;
  std::map<std::string, dno::ContactPlan> plans_;
  uint64_t next_id_ = 1;
  std::atomic<bool> draining_{false};
  std::map<std::string, int64_t> told_us_;  // during a drain: when each client was told
};

// Session ids: 1 to 32 characters of [A-Za-z0-9._-]; anything else (such as ZeroMQ's generated
// binary routing ids) is written as "zmq-" and its hex digits.
std::string session_id(const std::string& raw);

// The wire error code for a Status from the manager.
protocol::WireError wire_error(const Status& status);

// Tracker frames in runtime terms and back (the replay tool sends what a headset would), and
// poses back.
stream::TrackerInput to_input(const protocol::TrackerFrame& frame);
protocol::TrackerFrame to_frame(const stream::TrackerInput& input, uint32_t sequence);
protocol::PoseFrame to_pose_frame(const std::string& session, const protocol::TrackerFrame& frame,
                                  const stream::BodyFrame& body, int64_t received_us);

}  // namespace fusion::service
