// Everything fusion-serve can be told, in one struct: defaults, then a JSON config file, then
// flags, each overriding the last.
#pragma once

#include <string>
#include <vector>

#include "core/flags.h"
#include "core/status.h"
#include "stream/solver.h"

namespace fusion::service {

struct ServeParams {
  std::string model;                             // default: the prior in models/
  std::string zmq_in = "tcp://127.0.0.1:5570";   // ROUTER: tracker frames in
  std::string zmq_out = "tcp://127.0.0.1:5571";  // PUB: poses out
  std::string http = "127.0.0.1:8080";           // WebSocket, viewer files and /metrics
  std::string web_root;                          // default: the built viewer
  std::string token;                             // required from clients when set
  std::string token_file;            // the token is this file's first line (a mounted secret)
  std::vector<std::string> origins;  // WebSocket origins allowed besides loopback
  int max_sessions = 8;
  double idle_timeout_s = 10;
  // SIGTERM drains (Server::drain): not ready for drain_notice_s (the balancer's time to take
  // the instance out), then clients are told to reconnect and have drain_timeout_s to go.
  double drain_notice_s = 1;
  double drain_timeout_s = 10;
  int max_message_bytes = 64 * 1024;
  double max_frame_rate_hz = 240;  // per session; frames beyond it are dropped and counted
  int threads = 1;                 // the optimiser's compute threads (LibTorch's and OpenBLAS's)
  std::string vmc;                 // HOST:PORT of a VMC receiver (OSC over UDP); empty: none
  std::string vmc_session;         // the session that drives it; empty: the first with a pose
  std::string record_dir;          // every session's poses to DIR/<session>.fsnrec; empty: none
  std::string curve_key_file;      // ZeroMQ CURVE: a file holding the service's secret key (Z85)
  std::string plans_dir;           // contact plans live actions name; fusion-serve: the library
  std::string smplx;               // the user's SMPL-X model (.npz): answers on that body
  std::vector<float> betas;        // its shape (at most the file's shape dirs); empty: the mean
  // Its fingertip vertices, thumb to pinky, left then right; empty: SMPL-X's usual ones.
  std::vector<int> fingertip_vertices;
  stream::StreamParams stream;
};

// Flags: --model FILE --zmq-in URL --zmq-out URL --http HOST:PORT --bind ADDR --token TOKEN
// --config FILE --web-root DIR --max-sessions N --idle-timeout S --drain-notice S
// --drain-timeout S --token-file FILE --threads N --vmc HOST:PORT
// --vmc-session ID --record-dir DIR --curve-key-file FILE --plans DIR --smplx FILE. --bind replaces
// the host of all three endpoints. A non-loopback endpoint without a token is refused.
Result<ServeParams> parse_serve_args(int argc, char** argv);
// Those flags, for the usage text.
std::span<const Flag> serve_flags();

// JSON keys as the struct members ("betas": [numbers], "fingertip_vertices": [10 ids]);
// "stream": {"window", "hop", "ddim_steps", "min_steps",
// "max_steps", "learning_rate", "align_window", "speed_fit", "speed_fit_min_mps",
// "prior_weight", "orientation_weight", "fingertip_weight", "max_gap_s", "arm_blend_s",
// "contact_weight",
// "action_lead_s", "action_tail_s", "noise_t", "past_noise_t", "ramp_frames", "bf16",
// "carry_moments", "adam_beta1", "adam_beta2", "lookahead_frames", "recentre_m", "foot_lock",
// "foot_plant_m", "foot_release_m", "foot_release_s", "foot_follow_mps", "foot_step_m",
// "foot_reach", "max_lift_m", "smooth_answers", "smoothing_min_cutoff_hz", "smoothing_beta",
// "calibrate_height", "calibration_settle_s", "calibration_tau_s"}. Unknown keys fail.
Status apply_config(const std::string& path, ServeParams* params);

// Whether a ZeroMQ URL or HOST:PORT names only this machine.
bool is_loopback(const std::string& endpoint);

Status validate(const ServeParams& params);

// The CURVE key pair in `path` (the secret key, 40 Z85 characters, as --curve-keygen writes it):
// {public, secret}. Errors name the file, never the key.
Result<std::pair<std::string, std::string>> read_curve_key(const std::string& path);
// Writes a new secret key to `path` (mode 0600) and returns its public key.
Result<std::string> write_curve_key(const std::string& path);

}  // namespace fusion::service
