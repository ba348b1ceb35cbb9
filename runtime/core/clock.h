// Steady-clock helpers: monotonic timestamps in microseconds and a stopwatch.
// All functions are thread-safe; a Stopwatch belongs to one thread.
#pragma once

#include <chrono>
#include <cstdint>

namespace fusion {

using SteadyClock = std::chrono::steady_clock;

// Microseconds on the steady clock (arbitrary epoch, never goes backwards).
inline int64_t steady_now_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             SteadyClock::now().time_since_epoch())
      .count();
}

inline double us_to_ms(int64_t us) { return static_cast<double>(us) * 1e-3; }
inline double us_to_s(int64_t us) { return static_cast<double>(us) * 1e-6; }
inline int64_t s_to_us(double s) { return static_cast<int64_t>(s * 1e6); }

// Measures elapsed time since construction or the last restart().
class Stopwatch {
 public:
  Stopwatch() : start_(SteadyClock::now()) {}
  void restart() { start_ = SteadyClock::now(); }
  int64_t elapsed_us() const {
    return std::chrono::duration_cast<std::chrono::microseconds>(SteadyClock::now() - start_)
        .count();
  }
  double elapsed_ms() const { return us_to_ms(elapsed_us()); }
  double elapsed_s() const { return us_to_s(elapsed_us()); }

 private:
  SteadyClock::time_point start_;
};

}  // namespace fusion
