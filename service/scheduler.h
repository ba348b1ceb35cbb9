// The optimiser thread: whenever sessions are due it ticks them all in one batched pass, with as
// many steps as the time ticks take allows (stream::StepController), and once a second closes
// idle sessions. It never queues work: a session that missed ticks just slides further.
#pragma once

#include <atomic>
#include <thread>

#include "core/clock.h"
#include "service/metrics.h"
#include "service/params.h"
#include "service/sessions.h"
#include "stream/solver.h"

namespace fusion::service {

class Scheduler {
 public:
  Scheduler(const stream::StreamModel& model, SessionManager* sessions, Metrics* metrics);
  ~Scheduler() { stop(); }
  void start();
  void stop();

 private:
  void run();

  const stream::StreamModel& model_;
  SessionManager* sessions_;
  Metrics* metrics_;
  std::atomic<bool> running_{false};
  std::thread thread_;
};

}  // namespace fusion::service
