// The service's counters and latency histograms, rendered as Prometheus text for /metrics.
// Every member is safe to update from any thread (relaxed atomics).
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <string>

namespace fusion::service {

// Seconds, with fixed buckets from 0.1 ms to 1 s.
class Histogram {
 public:
  static constexpr std::array<double, 12> kBounds = {0.0001, 0.00025, 0.0005, 0.001, 0.0025, 0.005,
                                                     0.01,   0.025,   0.05,   0.1,   0.25,   1.0};
  void observe_us(int64_t us);
  // Prometheus lines for `name` (buckets, _sum, _count).
  std::string render(const std::string& name, const std::string& help) const;

 private:
  std::array<std::atomic<uint64_t>, kBounds.size() + 1> buckets_{};
  std::atomic<uint64_t> count_{0};
  std::atomic<uint64_t> sum_us_{0};
};

struct Metrics {
  std::atomic<int64_t> sessions{0};
  std::atomic<uint64_t> sessions_opened{0};
  std::atomic<uint64_t> sessions_expired{0};
  std::atomic<uint64_t> frames_in{0};
  std::atomic<uint64_t> poses_out{0};
  std::atomic<uint64_t> dropped_rate{0};   // frames over a session's rate limit
  std::atomic<uint64_t> dropped_stale{0};  // frames older than the session's newest
  std::atomic<uint64_t> bad_messages{0};
  std::atomic<uint64_t> rejected{0};  // opens refused (token, session limit)
  std::atomic<uint64_t> ticks{0};
  std::atomic<int64_t> steps_per_tick{0};
  std::atomic<int64_t> tick_sessions{0};
  std::atomic<int64_t> scheduler_beat_us{0};  // steady clock at the optimiser loop's last turn
  Histogram frame_latency;  // tracker frame received -> pose handed to the transport
  Histogram correction;     // the per-frame correction alone
  Histogram tick;           // one batched optimiser tick

  std::string render() const;
};

}  // namespace fusion::service
