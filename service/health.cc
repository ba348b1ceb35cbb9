#include "service/health.h"

#include "core/strings.h"

namespace fusion::service {

HealthAnswer Health::live(int64_t now_us) const {
  const int64_t beat = metrics_->scheduler_beat_us.load();
  if (started_ && beat > 0 && now_us - beat > kStuckUs)
    return {false, cat("the optimiser thread has not run for ",
                       static_cast<double>(now_us - beat) * 1e-6, " s")};
  return {true, "live"};
}

HealthAnswer Health::ready(int64_t now_us) const {
  if (!started_) return {false, "starting"};
  if (draining_) return {false, "draining: not taking sessions"};
  if (const HealthAnswer l = live(now_us); !l.ok) return l;
  const size_t open = sessions_->size();
  const std::string count = cat(open, " of ", params_.max_sessions, " sessions");
  if (static_cast<int>(open) >= params_.max_sessions) return {false, cat("full: ", count)};
  return {true, cat("ready: ", count)};
}

std::string Health::render_metrics(int64_t now_us) const {
  return cat("# HELP fusion_ready Whether the instance takes sessions now (its /ready).\n",
             "# TYPE fusion_ready gauge\n", "fusion_ready ", ready(now_us).ok ? 1 : 0, "\n",
             "# HELP fusion_draining Whether the instance is draining (SIGTERM).\n",
             "# TYPE fusion_draining gauge\n", "fusion_draining ", draining() ? 1 : 0, "\n");
}

}  // namespace fusion::service
