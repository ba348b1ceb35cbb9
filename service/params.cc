#include "service/params.h"

#include <fcntl.h>
#include <unistd.h>
#include <zmq.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>

#include "core/flags.h"
#include "core/strings.h"
#include "diffusion/schedule.h"

namespace fusion::service {
namespace {

using nlohmann::json;

Status bad(std::string message) {
  return Status::error(ErrorCode::kInvalidArgument, std::move(message));
}

// "tcp://HOST:PORT" or "HOST:PORT" -> HOST.
std::string host_of(const std::string& endpoint) {
  std::string s = endpoint;
  if (const auto p = s.find("://"); p != std::string::npos) s = s.substr(p + 3);
  if (const auto p = s.rfind(':'); p != std::string::npos) s = s.substr(0, p);
  if (s.size() > 1 && s.front() == '[' && s.back() == ']') s = s.substr(1, s.size() - 2);
  return s;
}

std::string with_host(const std::string& endpoint, const std::string& host) {
  const auto scheme = endpoint.find("://");
  const std::string prefix = scheme == std::string::npos ? "" : endpoint.substr(0, scheme + 3);
  const auto colon = endpoint.rfind(':');
  return prefix + host + (colon == std::string::npos ? "" : endpoint.substr(colon));
}

template <typename T>
Status get(const json& j, const char* key, T* out, std::set<std::string>* seen) {
  seen->insert(key);
  if (!j.contains(key)) return ok_status();
  try {
    *out = j.at(key).get<T>();
  } catch (const json::exception&) {
    return bad(cat("'", key, "' has the wrong type"));
  }
  return ok_status();
}

}  // namespace

bool is_loopback(const std::string& endpoint) {
  if (endpoint.rfind("ipc://", 0) == 0 || endpoint.rfind("inproc://", 0) == 0) return true;
  const std::string h = host_of(endpoint);
  return h == "127.0.0.1" || h == "localhost" || h == "::1" || h.rfind("127.", 0) == 0;
}

namespace {

// The token in `path`: its first line, without surrounding whitespace. Errors name the file,
// never its contents.
Result<std::string> read_token(const std::string& path) {
  std::ifstream f(path);
  std::string line;
  if (!f || !std::getline(f, line))
    return Status::error(ErrorCode::kIoError, cat("token file '", path, "': cannot read it"));
  const auto first = line.find_first_not_of(" \t\r");
  const auto last = line.find_last_not_of(" \t\r");
  if (first == std::string::npos)
    return Status::error(ErrorCode::kInvalidArgument, cat("token file '", path, "' is empty"));
  return line.substr(first, last - first + 1);
}

}  // namespace

Status apply_config(const std::string& path, ServeParams* p) {
  std::ifstream in(path);
  if (!in) return Status::error(ErrorCode::kNotFound, cat("config '", path, "': cannot open"));
  const json j = json::parse(in, nullptr, false);
  if (j.is_discarded() || !j.is_object())
    return Status::error(ErrorCode::kParseError, cat("config '", path, "': not a JSON object"));
  std::set<std::string> seen;
  Status s;
  const auto run = [&](Status st) {
    if (s.ok() && !st.ok()) s = std::move(st);
  };
  run(get(j, "model", &p->model, &seen));
  run(get(j, "zmq_in", &p->zmq_in, &seen));
  run(get(j, "zmq_out", &p->zmq_out, &seen));
  run(get(j, "http", &p->http, &seen));
  run(get(j, "web_root", &p->web_root, &seen));
  run(get(j, "token", &p->token, &seen));
  run(get(j, "origins", &p->origins, &seen));
  run(get(j, "max_sessions", &p->max_sessions, &seen));
  run(get(j, "idle_timeout_s", &p->idle_timeout_s, &seen));
  run(get(j, "drain_notice_s", &p->drain_notice_s, &seen));
  run(get(j, "drain_timeout_s", &p->drain_timeout_s, &seen));
  run(get(j, "max_message_bytes", &p->max_message_bytes, &seen));
  run(get(j, "max_frame_rate_hz", &p->max_frame_rate_hz, &seen));
  run(get(j, "threads", &p->threads, &seen));
  run(get(j, "vmc", &p->vmc, &seen));
  run(get(j, "vmc_session", &p->vmc_session, &seen));
  run(get(j, "record_dir", &p->record_dir, &seen));
  run(get(j, "curve_key_file", &p->curve_key_file, &seen));
  run(get(j, "token_file", &p->token_file, &seen));
  run(get(j, "plans_dir", &p->plans_dir, &seen));
  run(get(j, "smplx", &p->smplx, &seen));
  run(get(j, "betas", &p->betas, &seen));
  run(get(j, "fingertip_vertices", &p->fingertip_vertices, &seen));
  seen.insert("stream");
  if (j.contains("stream")) {
    const json& js = j.at("stream");
    std::set<std::string> stream_seen;
    stream::StreamParams& sp = p->stream;
    run(get(js, "window", &sp.window, &stream_seen));
    run(get(js, "hop", &sp.hop, &stream_seen));
    run(get(js, "ddim_steps", &sp.ddim_steps, &stream_seen));
    run(get(js, "min_steps", &sp.min_steps, &stream_seen));
    run(get(js, "max_steps", &sp.max_steps, &stream_seen));
    run(get(js, "tick_budget", &sp.tick_budget, &stream_seen));
    run(get(js, "learning_rate", &sp.learning_rate, &stream_seen));
    run(get(js, "align_window", &sp.align_window, &stream_seen));
    run(get(js, "speed_fit", &sp.speed_fit, &stream_seen));
    run(get(js, "speed_fit_min_mps", &sp.speed_fit_min_mps, &stream_seen));
    run(get(js, "prior_weight", &sp.prior_weight, &stream_seen));
    run(get(js, "orientation_weight", &sp.orientation_weight, &stream_seen));
    run(get(js, "fingertip_weight", &sp.fingertip_weight, &stream_seen));
    run(get(js, "max_gap_s", &sp.max_gap_s, &stream_seen));
    run(get(js, "arm_blend_s", &sp.arm_blend_s, &stream_seen));
    run(get(js, "contact_weight", &sp.contact_weight, &stream_seen));
    run(get(js, "action_lead_s", &sp.action_lead_s, &stream_seen));
    run(get(js, "action_tail_s", &sp.action_tail_s, &stream_seen));
    run(get(js, "noise_t", &sp.noise_t, &stream_seen));
    run(get(js, "past_noise_t", &sp.past_noise_t, &stream_seen));
    run(get(js, "ramp_frames", &sp.ramp_frames, &stream_seen));
    run(get(js, "bf16", &sp.bf16, &stream_seen));
    run(get(js, "carry_moments", &sp.carry_moments, &stream_seen));
    run(get(js, "adam_beta1", &sp.adam_beta1, &stream_seen));
    run(get(js, "adam_beta2", &sp.adam_beta2, &stream_seen));
    run(get(js, "lookahead_frames", &sp.lookahead_frames, &stream_seen));
    run(get(js, "recentre_m", &sp.recentre_m, &stream_seen));
    run(get(js, "foot_lock", &sp.foot_lock, &stream_seen));
    run(get(js, "foot_plant_m", &sp.foot_plant_m, &stream_seen));
    run(get(js, "foot_release_m", &sp.foot_release_m, &stream_seen));
    run(get(js, "foot_release_s", &sp.foot_release_s, &stream_seen));
    run(get(js, "foot_follow_mps", &sp.foot_follow_mps, &stream_seen));
    run(get(js, "foot_step_m", &sp.foot_step_m, &stream_seen));
    run(get(js, "foot_reach", &sp.foot_reach, &stream_seen));
    run(get(js, "foot_floor_m", &sp.foot_floor_m, &stream_seen));
    run(get(js, "max_lift_m", &sp.correction.max_lift_m, &stream_seen));
    run(get(js, "smooth_answers", &sp.smoothing.enabled, &stream_seen));
    run(get(js, "smoothing_min_cutoff_hz", &sp.smoothing.min_cutoff_hz, &stream_seen));
    run(get(js, "smoothing_beta", &sp.smoothing.beta, &stream_seen));
    run(get(js, "calibrate_height", &sp.calibration.enabled, &stream_seen));
    run(get(js, "calibration_settle_s", &sp.calibration.settle_s, &stream_seen));
    run(get(js, "calibration_tau_s", &sp.calibration.tau_s, &stream_seen));
    if (js.is_object())
      for (const auto& [k, v] : js.items())
        if (!stream_seen.count(k)) run(bad(cat("unknown key 'stream.", k, "'")));
  }
  for (const auto& [k, v] : j.items())
    if (!seen.count(k)) run(bad(cat("unknown key '", k, "'")));
  return s.ok() ? s : s.with_context(cat("config '", path, "'"));
}

Status validate(const ServeParams& p) {
  if (p.max_sessions < 1) return bad("max_sessions must be at least 1");
  if (p.idle_timeout_s <= 0) return bad("idle_timeout_s must be positive");
  if (p.drain_notice_s < 0 || p.drain_timeout_s < 0)
    return bad("drain_notice_s and drain_timeout_s must not be negative");
  if (p.max_message_bytes < 1024) return bad("max_message_bytes must be at least 1024");
  if (p.threads < 1) return bad("threads must be at least 1");
  const stream::StreamParams& s = p.stream;
  if (s.window < 2 * s.hop || s.hop < 1 || s.window > 120)
    return bad("stream.window must be in [2 hop, 120] and hop at least 1");
  if (s.ddim_steps < 1 || s.min_steps < 1 || s.max_steps < s.min_steps)
    return bad("stream: ddim_steps and min_steps at least 1, max_steps at least min_steps");
  if (!(s.tick_budget > 0) || s.tick_budget > 10)
    return bad("stream.tick_budget must be in (0, 10] (a fraction of the hop's time)");
  if (s.noise_t < 1 || s.noise_t >= diffusion::kDiffusionSteps || s.past_noise_t < 0 ||
      s.past_noise_t > s.noise_t || s.ramp_frames < 1 || s.ramp_frames > s.window ||
      s.lookahead_frames < 0 || s.lookahead_frames > s.window - 2 * s.hop || !(s.recentre_m > 0) ||
      !(s.foot_plant_m < s.foot_release_m) || s.foot_release_s < 0 || !(s.foot_follow_mps >= 0) ||
      !(s.foot_step_m >= 0) || s.foot_step_m > 0.5 || !(s.foot_reach >= 1.0) ||
      s.foot_reach > 1.5 || !(s.speed_fit >= 0) || s.speed_fit > 2 || !(s.speed_fit_min_mps >= 0) ||
      s.speed_fit_min_mps > 2)
    return bad(cat("stream: noise_t must be in [1, ", diffusion::kDiffusionSteps - 1,
                   "], past_noise_t in [0, noise_t], ramp_frames in [1, window] and ",
                   "lookahead_frames in [0, window - 2 hop], recentre_m positive, foot_plant_m ",
                   "below foot_release_m, foot_release_s and foot_follow_mps at least 0, ",
                   "foot_step_m in [0, 0.5], foot_reach in [1, 1.5], speed_fit and "
                   "speed_fit_min_mps in [0, 2]"));
  if (!(s.foot_floor_m >= 0) || s.foot_floor_m >= s.foot_plant_m)
    return bad("stream: foot_floor_m must be in [0, foot_plant_m)");
  if (!(s.adam_beta1 >= 0 && s.adam_beta1 < 1 && s.adam_beta2 >= 0 && s.adam_beta2 < 1))
    return bad("stream: adam_beta1 and adam_beta2 must be in [0, 1)");
  if (!(s.fingertip_weight >= 0) || s.fingertip_weight > 10)
    return bad("stream.fingertip_weight must be in [0, 10]");
  if (!(s.smoothing.min_cutoff_hz > 0) || !(s.smoothing.beta >= 0))
    return bad("stream: smoothing_min_cutoff_hz must be positive, smoothing_beta at least 0");
  for (const float b : p.betas)
    if (!std::isfinite(b) || std::abs(b) > 10) return bad("betas must be finite, within +-10");
  if ((!p.betas.empty() || !p.fingertip_vertices.empty()) && p.smplx.empty())
    return bad("betas and fingertip_vertices need an SMPL-X model (--smplx)");
  if (!p.fingertip_vertices.empty() &&
      p.fingertip_vertices.size() != static_cast<size_t>(body::kNumFingertips))
    return bad(cat("fingertip_vertices: ", p.fingertip_vertices.size(), " given, ",
                   body::kNumFingertips, " wanted (thumb to pinky, left then right)"));
  if (!(s.calibration.settle_s >= 0) || !(s.calibration.tau_s > 0))
    return bad("stream: calibration_settle_s must be at least 0 and calibration_tau_s positive");
  for (const std::string& e : {p.zmq_in, p.zmq_out, p.http}) {
    if (!is_loopback(e) && p.token.empty())
      return bad(cat("'", e, "' is reachable from other machines: set a token (--token or ",
                     "\"token\" in the config) to bind beyond loopback"));
  }
  return ok_status();
}

Result<std::pair<std::string, std::string>> read_curve_key(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Status::error(ErrorCode::kNotFound, cat("curve key '", path, "': cannot open"));
  std::string secret;
  std::getline(in, secret);
  while (!secret.empty() && std::isspace(static_cast<unsigned char>(secret.back())))
    secret.pop_back();
  char public_key[41];
  if (secret.size() != 40 || zmq_curve_public(public_key, secret.c_str()) != 0)
    return Status::error(ErrorCode::kInvalidArgument,
                         cat("curve key '", path,
                             "': not a CURVE secret key (40 Z85 characters; fusion-serve "
                             "--curve-keygen FILE writes one)"));
  return std::pair{std::string(public_key, 40), secret};
}

Result<std::string> write_curve_key(const std::string& path) {
  char public_key[41], secret_key[41];
  if (zmq_curve_keypair(public_key, secret_key) != 0)
    return Status::error(ErrorCode::kUnsupported, "this libzmq has no CURVE support");
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
  if (fd < 0) return Status::error(ErrorCode::kIoError, cat("'", path, "': cannot create"));
  const std::string line = cat(secret_key, "\n");
  const bool written = ::write(fd, line.data(), line.size()) == static_cast<ssize_t>(line.size());
  ::close(fd);
  if (!written) return Status::error(ErrorCode::kIoError, cat("'", path, "': write failed"));
  return std::string(public_key, 40);
}

std::span<const Flag> serve_flags() {
  static constexpr Flag kFlags[] = {
      {"--model", "FILE", "the prior (default: the shipped one)"},
      {"--zmq-in", "URL", "the ROUTER tracker frames come in on (default tcp://127.0.0.1:5570)"},
      {"--zmq-out", "URL", "the PUB poses go out on (default tcp://127.0.0.1:5571)"},
      {"--http", "HOST:PORT", "WebSocket, the viewer and /metrics (default 127.0.0.1:8080)"},
      {"--bind", "ADDR", "the host of all three endpoints"},
      {"--token", "TOKEN", "clients must give it (required beyond loopback)"},
      {"--token-file", "FILE", "the token, read from a file (a mounted secret)"},
      {"--config", "FILE", "a JSON config (service/params.h); flags override it"},
      {"--web-root", "DIR", "the viewer's files (default: the built viewer)"},
      {"--max-sessions", "N", "sessions at once (default 8)"},
      {"--idle-timeout", "S", "a session without frames this long closes (default 10)"},
      {"--drain-notice", "S", "SIGTERM: not ready this long before clients move (default 1)"},
      {"--drain-timeout", "S", "then wait at most this long for them to go (default 10)"},
      {"--threads", "N", "LibTorch's and OpenBLAS's threads for the optimiser (default 1)"},
      {"--vmc", "HOST:PORT", "a VMC receiver (OSC over UDP) to drive"},
      {"--vmc-session", "ID", "the session that drives it (default: the first)"},
      {"--record-dir", "DIR", "every session's poses to DIR/<session>.fsnrec"},
      {"--curve-key-file", "FILE", "ZeroMQ CURVE: the service's secret key"},
      {"--plans", "DIR", "the contact plans live actions name"},
      {"--smplx", "FILE", "the user's SMPL-X model (.npz): answers on that body"},
  };
  return kFlags;
}

Result<ServeParams> parse_serve_args(int argc, char** argv) {
  ServeParams p;
  FUSION_ASSIGN_OR_RETURN(const Flags parsed, Flags::parse(argc, argv, serve_flags()));
  const auto& flags = parsed.in_order();
  for (const auto& [name, value] : flags)  // the config first, so flags override it
    if (name == "--config") FUSION_RETURN_IF_ERROR(apply_config(value, &p));
  std::string bind;
  for (const auto& [name, value] : flags) {
    const auto number = [&](auto* out) -> Status {
      try {
        size_t used = 0;
        const double v = std::stod(value, &used);
        if (used != value.size()) throw std::invalid_argument(value);
        *out = static_cast<std::remove_reference_t<decltype(*out)>>(v);
      } catch (const std::exception&) {
        return bad(cat(name, ": '", value, "' is not a number"));
      }
      return ok_status();
    };
    if (name == "--config") continue;
    if (name == "--model")
      p.model = value;
    else if (name == "--zmq-in")
      p.zmq_in = value;
    else if (name == "--zmq-out")
      p.zmq_out = value;
    else if (name == "--http")
      p.http = value;
    else if (name == "--web-root")
      p.web_root = value;
    else if (name == "--token")
      p.token = value;
    else if (name == "--token-file")
      p.token_file = value;
    else if (name == "--bind")
      bind = value;
    else if (name == "--vmc")
      p.vmc = value;
    else if (name == "--vmc-session")
      p.vmc_session = value;
    else if (name == "--record-dir")
      p.record_dir = value;
    else if (name == "--curve-key-file")
      p.curve_key_file = value;
    else if (name == "--plans")
      p.plans_dir = value;
    else if (name == "--smplx")
      p.smplx = value;
    else if (name == "--max-sessions")
      FUSION_RETURN_IF_ERROR(number(&p.max_sessions));
    else if (name == "--idle-timeout")
      FUSION_RETURN_IF_ERROR(number(&p.idle_timeout_s));
    else if (name == "--threads")
      FUSION_RETURN_IF_ERROR(number(&p.threads));
    else if (name == "--drain-notice")
      FUSION_RETURN_IF_ERROR(number(&p.drain_notice_s));
    else if (name == "--drain-timeout")
      FUSION_RETURN_IF_ERROR(number(&p.drain_timeout_s));
    else
      return bad(cat("unknown flag '", name, "'"));
  }
  // The token file (flag or config) unless --token itself was given: flags win.
  const bool token_flag =
      std::any_of(flags.begin(), flags.end(), [](const auto& f) { return f.first == "--token"; });
  if (!p.token_file.empty() && !token_flag) {
    FUSION_ASSIGN_OR_RETURN(p.token, read_token(p.token_file));
  }
  if (!bind.empty()) {
    p.zmq_in = with_host(p.zmq_in, bind);
    p.zmq_out = with_host(p.zmq_out, bind);
    p.http = with_host(p.http, bind);
  }
  FUSION_RETURN_IF_ERROR(validate(p));
  return p;
}

}  // namespace fusion::service
