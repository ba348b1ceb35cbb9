#include "service/metrics.h"

#include "core/strings.h"

namespace fusion::service {

void Histogram::observe_us(int64_t us) {
  const double s = static_cast<double>(us) * 1e-6;
  size_t i = 0;
  while (i < kBounds.size() && s > kBounds[i]) ++i;
  buckets_[i].fetch_add(1, std::memory_order_relaxed);
  count_.fetch_add(1, std::memory_order_relaxed);
  sum_us_.fetch_add(static_cast<uint64_t>(us < 0 ? 0 : us), std::memory_order_relaxed);
}

std::string Histogram::render(const std::string& name, const std::string& help) const {
  std::string out = cat("# HELP ", name, " ", help, "\n# TYPE ", name, " histogram\n");
  uint64_t cumulative = 0;
  for (size_t i = 0; i < kBounds.size(); ++i) {
    cumulative += buckets_[i].load(std::memory_order_relaxed);
    out += cat(name, "_bucket{le=\"", kBounds[i], "\"} ", cumulative, "\n");
  }
  cumulative += buckets_[kBounds.size()].load(std::memory_order_relaxed);
  out += cat(name, "_bucket{le=\"+Inf\"} ", cumulative, "\n");
  out += cat(name, "_sum ", static_cast<double>(sum_us_.load()) * 1e-6, "\n");
  out += cat(name, "_count ", count_.load(), "\n");
  return out;
}

std::string Metrics::render() const {
  const auto line = [](const char* name, const char* type, const char* help, const auto& value) {
    return cat("# HELP ", name, " ", help, "\n# TYPE ", name, " ", type, "\n", name, " ",
               value.load(std::memory_order_relaxed), "\n");
  };
  std::string out;
  out += line("fusion_sessions", "gauge", "Open sessions.", sessions);
  out += line("fusion_sessions_opened_total", "counter", "Sessions opened or resumed.",
              sessions_opened);
  out += line("fusion_sessions_expired_total", "counter", "Sessions closed for idleness.",
              sessions_expired);
  out += line("fusion_frames_in_total", "counter", "Tracker frames received.", frames_in);
  out += line("fusion_poses_out_total", "counter", "Poses sent to clients.", poses_out);
  out += cat("# HELP fusion_frames_dropped_total Tracker frames not used.\n",
             "# TYPE fusion_frames_dropped_total counter\n",
             "fusion_frames_dropped_total{reason=\"rate\"} ", dropped_rate.load(), "\n",
             "fusion_frames_dropped_total{reason=\"stale\"} ", dropped_stale.load(), "\n");
  out += line("fusion_bad_messages_total", "counter", "Messages that failed verification.",
              bad_messages);
  out += line("fusion_rejected_total", "counter", "Session opens refused.", rejected);
  out += line("fusion_ticks_total", "counter", "Optimiser ticks.", ticks);
  out +=
      line("fusion_optimizer_steps_per_tick", "gauge", "Steps in the last tick.", steps_per_tick);
  out += line("fusion_tick_sessions", "gauge", "Sessions in the last tick.", tick_sessions);
  out += frame_latency.render("fusion_frame_latency_seconds",
                              "Tracker frame received to pose handed to the transport.");
  out += correction.render("fusion_correction_seconds", "Per-frame correction.");
  out += tick.render("fusion_tick_seconds", "One batched optimiser tick.");
  return out;
}

}  // namespace fusion::service
