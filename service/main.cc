// fusion-serve: keeps the prior warm and turns tracker streams into full SMPL-X bodies.
//
//   fusion-serve [--model FILE] [--zmq-in URL] [--zmq-out URL] [--http HOST:PORT] [--bind ADDR]
//                [--token TOKEN] [--config FILE] [--web-root DIR] [--max-sessions N]
//                [--idle-timeout S] [--threads N]
//
// Loopback only unless --bind (or an endpoint) says otherwise, and then only with a token.
// SIGINT or SIGTERM stops it cleanly.
#include <ATen/Parallel.h>

#include <csignal>
#include <cstdio>
#include <filesystem>

#include "body/body_model.h"
#include "core/log.h"
#include "diffusion/trainer.h"
#include "service/fanout.h"
#include "service/metrics.h"
#include "service/params.h"
#include "service/scheduler.h"
#include "service/sessions.h"
#include "service/ws_transport.h"
#include "service/zmq_transport.h"
#include "stream/solver.h"

namespace {

using namespace fusion;

constexpr const char* kUsage =
    "usage: fusion-serve [--model FILE] [--zmq-in URL] [--zmq-out URL] [--http HOST:PORT]\n"
    "                    [--bind ADDR] [--token TOKEN] [--config FILE] [--web-root DIR]\n"
    "                    [--max-sessions N] [--idle-timeout S] [--threads N]\n";

// Loads the model and solves one window, so the first client does not pay for it and a broken
// model fails now rather than in a session.
Result<std::unique_ptr<stream::StreamModel>> load(const service::ServeParams& p) {
  FUSION_ASSIGN_OR_RETURN(diffusion::Prior prior, diffusion::load_prior(p.model));
  auto model = std::make_unique<stream::StreamModel>(std::move(prior),
                                                     body::BodyModel::default_body(), p.stream);
  stream::Session warm(*model, 0, 1);
  body::FkFrame fk;
  body::forward_kinematics(model->body(), body::Pose::rest(), &fk);
  for (int i = 0; i < 4; ++i)
    warm.observe(stream::tracker_input(model->body(), fk, stream::kPartHead, i * 33'333), 0);
  stream::Session* batch[] = {&warm};
  const stream::TickStats s = stream::tick(*model, batch, p.stream.max_steps, 0);
  log::info("serve", "prior '", p.model, "' (step ", model->prior().step, ") warm: a tick of ",
            s.steps, " steps took ", s.duration_us / 1000, " ms");
  return model;
}

int serve(int argc, char** argv) {
  Result<service::ServeParams> parsed = service::parse_serve_args(argc, argv);
  if (!parsed.ok()) {
    std::fprintf(stderr, "fusion-serve: %s\n%s", parsed.status().message().c_str(), kUsage);
    return 2;
  }
  service::ServeParams params = std::move(parsed).value();
  if (params.model.empty()) params.model = FUSION_DEFAULT_MODEL;
  if (params.web_root.empty() && std::filesystem::is_directory(FUSION_WEB_ROOT))
    params.web_root = FUSION_WEB_ROOT;

  // Signals go to the main thread only, which waits for them below.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  at::set_num_threads(params.threads);
  Result<std::unique_ptr<stream::StreamModel>> model = load(params);
  if (!model.ok()) {
    std::fprintf(stderr, "fusion-serve: cannot load the model: %s\n",
                 model.status().message().c_str());
    return 1;
  }
  service::Metrics metrics;
  service::SessionManager sessions(*model.value(), params, &metrics);
  service::Fanout fanout;
  service::ZmqTransport zmq(params, &sessions, &metrics, &fanout);
  service::WsTransport ws(params, &sessions, &metrics, &fanout);
  fanout.add(&zmq);
  fanout.add(&ws);
  for (Status s : {zmq.start(), ws.start()}) {
    if (!s.ok()) {
      std::fprintf(stderr, "fusion-serve: %s\n", s.message().c_str());
      return 1;
    }
  }
  service::Scheduler scheduler(*model.value(), &sessions, &metrics);
  scheduler.start();
  const std::string host = params.http.substr(0, params.http.rfind(':'));
  log::info("serve", "ready: open http://", host, ":", ws.port(), "/");

  int signal = 0;
  sigwait(&signals, &signal);
  log::info("serve", signal == SIGINT ? "SIGINT" : "SIGTERM", ": stopping");
  scheduler.stop();
  zmq.stop();
  ws.stop();
  log::info("serve", "stopped after ", metrics.frames_in.load(), " frames in, ",
            metrics.poses_out.load(), " poses out");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    if (std::string_view(argv[i]) == "--help" || std::string_view(argv[i]) == "-h") {
      std::fputs(kUsage, stdout);
      return 0;
    }
  }
  return serve(argc, argv);
}
