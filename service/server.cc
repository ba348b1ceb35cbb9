#include "service/server.h"

#include <algorithm>
#include <chrono>
#include <thread>

#include "body/smplx_model.h"
#include "core/clock.h"
#include "core/log.h"
#include "core/strings.h"
#include "diffusion/trainer.h"

namespace fusion::service {

Server::Server(const stream::StreamModel& model, ServeParams params)
    : model_(model),
      params_(std::move(params)),
      sessions_(model, params_, &metrics_),
      health_(params_, &sessions_, &metrics_),
      zmq_(params_, &sessions_, &metrics_, &fanout_),
      ws_(params_, &sessions_, &metrics_, &fanout_, &health_),
      scheduler_(model, &sessions_, &metrics_) {
  fanout_.add(&zmq_);
  fanout_.add(&ws_);
}

Status Server::start() {
  FUSION_RETURN_IF_ERROR(validate(params_));
  if (!params_.plans_dir.empty()) {
    FUSION_ASSIGN_OR_RETURN(auto plans, dno::load_contact_plans(params_.plans_dir, model_.body()));
    log::info("serve", plans.size(), " contact plans for live actions from ", params_.plans_dir);
    sessions_.set_plans(std::move(plans));
  }
  if (!params_.vmc.empty() && !vmc_) {
    FUSION_ASSIGN_OR_RETURN(vmc_, VmcSink::open(params_.vmc, params_.vmc_session, model_.body()));
    fanout_.add(vmc_.get());
  }
  if (!params_.record_dir.empty() && !recorder_) {
    FUSION_ASSIGN_OR_RETURN(recorder_, RecordSink::open(params_.record_dir));
    fanout_.add(recorder_.get());
  }
  FUSION_RETURN_IF_ERROR(zmq_.start());
  if (Status s = ws_.start(); !s.ok()) {
    zmq_.stop();
    return s;
  }
  scheduler_.start();
  started_ = true;
  health_.set_started();  // the prior was warmed by load_model()
  return ok_status();
}

int Server::drain(double notice_s, double timeout_s, const std::function<bool()>& interrupted) {
  const int64_t start = steady_now_us();
  const auto waited_s = [&] { return static_cast<double>(steady_now_us() - start) * 1e-6; };
  const auto wait_until = [&](double s, const std::function<bool()>& done) {
    while (waited_s() < s && !done() && !interrupted())
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
  };
  health_.set_draining();
  log::info("serve", "draining: not ready; ", sessions_.size(), " sessions, ", connections(),
            " connections; clients told to reconnect in ", notice_s, " s");
  wait_until(notice_s, [] { return false; });
  sessions_.drain();
  zmq_.tell_reconnect();
  ws_.tell_reconnect();
  wait_until(notice_s + timeout_s, [&] { return connections() == 0; });
  const int left = connections();
  if (left == 0)
    log::info("serve", "drained in ", waited_s(), " s: every client has gone");
  else
    log::warning("serve", "drain: ", left, " connections still open after ", waited_s(), " s");
  return left;
}

void Server::stop() {
  if (!started_) return;
  started_ = false;
  scheduler_.stop();
  zmq_.stop();
  ws_.stop();
}

Result<std::unique_ptr<stream::StreamModel>> load_model(const ServeParams& p) {
  FUSION_ASSIGN_OR_RETURN(diffusion::Prior prior, diffusion::load_prior(p.model));
  std::shared_ptr<const body::BodyModel> own;
  if (!p.smplx.empty()) {
    FUSION_ASSIGN_OR_RETURN(body::SmplxModel smplx, body::SmplxModel::load(p.smplx));
    const auto file = std::make_shared<const body::SmplxModel>(std::move(smplx));
    if (static_cast<int64_t>(p.betas.size()) > file->num_shape_dirs())
      return Status::error(ErrorCode::kInvalidArgument,
                           cat("betas: ", p.betas.size(), " given, '", p.smplx, "' has ",
                               file->num_shape_dirs(), " shape directions"));
    std::array<int, body::kNumFingertips> tips = body::kSmplxFingertipVertices;
    if (!p.fingertip_vertices.empty())
      std::copy(p.fingertip_vertices.begin(), p.fingertip_vertices.end(), tips.begin());
    FUSION_ASSIGN_OR_RETURN(own, body::BodyModel::from_smplx(file, p.betas, tips));
    log::info("serve", "answers on the SMPL-X body of '", p.smplx, "' (", p.betas.size(),
              " betas, ", own->height_m(), " m)");
  }
  auto model = std::make_unique<stream::StreamModel>(
      std::move(prior), body::BodyModel::default_body(), p.stream, std::move(own));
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

}  // namespace fusion::service
