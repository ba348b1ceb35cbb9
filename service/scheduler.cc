#include "service/scheduler.h"

#include <sys/resource.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>

#include "core/log.h"

namespace fusion::service {

Scheduler::Scheduler(const stream::StreamModel& model, SessionManager* sessions, Metrics* metrics)
    : model_(model), sessions_(sessions), metrics_(metrics) {}

void Scheduler::start() {
  running_ = true;
  thread_ = std::thread([this] { run(); });
}

void Scheduler::stop() {
  running_ = false;
  if (thread_.joinable()) thread_.join();
}

void Scheduler::run() {
  // The optimiser is throughput work, the transports' answers latency work: on a machine with
  // few cores a tracker frame's answer must not wait for the tick's time slice to end. Linux
  // applies a thread id's priority to that thread alone (and to threads it starts later).
  constexpr int kOptimizerNice = 10;
  if (::setpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()), kOptimizerNice) != 0)
    log::warning("scheduler", "cannot lower the optimiser's priority: ", std::strerror(errno));
  stream::StepController steps(model_.params());
  int64_t last_expiry = steady_now_us();
  while (running_) {
    metrics_->scheduler_beat_us = steady_now_us();
    const auto due = sessions_->due();
    if (due.empty()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    } else {
      std::vector<stream::Session*> batch;
      for (const auto& e : due) batch.push_back(e->session.get());
      try {
        const stream::TickStats s = stream::tick(model_, batch, steps.steps(), steady_now_us());
        steps.record(s.duration_us);
        metrics_->ticks++;
        metrics_->steps_per_tick = s.steps;
        metrics_->tick_sessions = s.sessions;
        metrics_->tick.observe_us(s.duration_us);
      } catch (const std::exception& e) {
        // A tick that fails (it should not) costs that tick only; sessions answer on.
        log::error("scheduler", "tick failed: ", e.what());
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
    }
    if (const int64_t t = steady_now_us(); t - last_expiry > 1'000'000) {
      sessions_->expire(t);
      last_expiry = t;
    }
  }
}

}  // namespace fusion::service
