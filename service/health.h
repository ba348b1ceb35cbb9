// What a load balancer and an orchestrator ask an instance, over HTTP on the service's port:
// /live (the process works: its optimiser thread has run lately) and /ready (send it sessions:
// started, the prior warm, room for one more session, not draining). A balancer takes an
// instance that is not ready out of rotation; an orchestrator restarts one that is not live.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>

#include "service/metrics.h"
#include "service/params.h"
#include "service/sessions.h"

namespace fusion::service {

struct HealthAnswer {
  bool ok = false;
  std::string text;  // one line, for a person reading the probe's log
};

class Health {
 public:
  // The optimiser thread counts as stuck after this long without a loop (a tick of 16 sessions
  // takes under half a second).
  static constexpr int64_t kStuckUs = 10'000'000;

  Health(const ServeParams& params, const SessionManager* sessions, const Metrics* metrics)
      : params_(params), sessions_(sessions), metrics_(metrics) {}

  void set_started() { started_ = true; }    // every transport bound, the scheduler running
  void set_draining() { draining_ = true; }  // SIGTERM: no new sessions from the balancer
  bool draining() const { return draining_.load(); }

  HealthAnswer live(int64_t now_us) const;
  HealthAnswer ready(int64_t now_us) const;
  // fusion_ready and fusion_draining, in the Prometheus text format.
  std::string render_metrics(int64_t now_us) const;

 private:
  const ServeParams& params_;
  const SessionManager* sessions_;
  const Metrics* metrics_;
  std::atomic<bool> started_{false};
  std::atomic<bool> draining_{false};
};

}  // namespace fusion::service
