// fusion-serve: keeps the prior warm and turns tracker streams into full SMPL-X bodies.
//
//   fusion-serve [--model FILE] [--zmq-in URL] [--zmq-out URL] [--http HOST:PORT] [--bind ADDR]
//                [--token TOKEN] [--config FILE] [--web-root DIR] [--max-sessions N]
//                [--idle-timeout S] [--threads N] [--vmc HOST:PORT [--vmc-session ID]]
//                [--record-dir DIR] [--curve-key-file FILE] [--plans DIR]
//   fusion-serve --curve-keygen FILE   (a CURVE secret key for ZeroMQ encryption; prints the
//                                       public key clients need)
//
// Loopback only unless --bind (or an endpoint) says otherwise, and then only with a token.
// SIGTERM drains (the balancer takes the instance out, clients are told to reconnect elsewhere,
// then it stops: service/server.h); SIGINT, or a second signal during a drain, stops at once.

#include <csignal>
#include <cstdio>
#include <filesystem>

#include "core/log.h"
#include "core/threads.h"
#include "service/params.h"
#include "service/server.h"
#include "stream/solver.h"

namespace {

using namespace fusion;

constexpr const char* kSynopsis[] = {"[flags]", "--curve-keygen FILE"};

std::string usage_text() { return usage("fusion-serve", kSynopsis, service::serve_flags()); }

int serve(int argc, char** argv) {
  if (argc == 3 && std::string_view(argv[1]) == "--curve-keygen") {
    Result<std::string> key = service::write_curve_key(argv[2]);
    if (!key.ok()) {
      std::fprintf(stderr, "fusion-serve: %s\n", key.status().message().c_str());
      return 1;
    }
    std::printf(
        "secret key written to %s (mode 0600): pass it with --curve-key-file\n"
        "clients' curve_server_key: %s\n",
        argv[2], key.value().c_str());
    return 0;
  }
  Result<service::ServeParams> parsed = service::parse_serve_args(argc, argv);
  if (!parsed.ok()) {
    std::fprintf(stderr, "fusion-serve: %s\n%s", parsed.status().message().c_str(),
                 usage_text().c_str());
    return 2;
  }
  service::ServeParams params = std::move(parsed).value();
  if (params.model.empty()) params.model = FUSION_DEFAULT_MODEL;
  if (params.web_root.empty() && std::filesystem::is_directory(FUSION_WEB_ROOT))
    params.web_root = FUSION_WEB_ROOT;
  if (params.plans_dir.empty() && std::filesystem::is_directory(FUSION_CONTACT_PLANS))
    params.plans_dir = FUSION_CONTACT_PLANS;

  // Signals go to the main thread only, which waits for them below.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  set_compute_threads(params.threads);  // LibTorch's and OpenBLAS's (core/threads.h)
  Result<std::unique_ptr<stream::StreamModel>> model = service::load_model(params);
  if (!model.ok()) {
    std::fprintf(stderr, "fusion-serve: cannot load the model: %s\n",
                 model.status().message().c_str());
    return 1;
  }
  service::Server server(*model.value(), params);
  if (Status s = server.start(); !s.ok()) {
    std::fprintf(stderr, "fusion-serve: %s\n", s.message().c_str());
    return 1;
  }
  const std::string host = params.http.substr(0, params.http.rfind(':'));
  log::info("serve", "ready: open http://", host, ":", server.http_port(), "/");

  int signal = 0;
  sigwait(&signals, &signal);
  if (signal == SIGTERM) {
    const timespec now{0, 0};
    const auto interrupted = [&] { return sigtimedwait(&signals, nullptr, &now) > 0; };
    server.drain(params.drain_notice_s, params.drain_timeout_s, interrupted);
  }
  log::info("serve", signal == SIGINT ? "SIGINT" : "SIGTERM", ": stopping");
  server.stop();
  log::info("serve", "stopped after ", server.metrics().frames_in.load(), " frames in, ",
            server.metrics().poses_out.load(), " poses out");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    if (std::string_view(argv[i]) == "--help" || std::string_view(argv[i]) == "-h") {
      std::fputs(usage_text().c_str(), stdout);
      return 0;
    }
  }
  return serve(argc, argv);
}
