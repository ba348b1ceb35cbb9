#include "dno/optimizer.h"

#include <ATen/autocast_mode.h>
#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>

#include "core/strings.h"
#include "diffusion/ddim.h"

namespace fusion::dno {
namespace {

double learning_rate(const Stage& s, int step) {
  double lr = s.learning_rate;
  if (s.warmup > 0 && step < s.warmup) lr *= static_cast<double>(step + 1) / s.warmup;
  const int decay_start = s.steps - s.decay;
  if (s.decay > 0 && step >= decay_start)
    lr *= 0.5 * (1 + std::cos(M_PI * (step - decay_start) / s.decay));
  return lr;
}

constexpr double kFastFootWeight = 100;

Stage stage(int steps, int k, double lr, int warmup, int decay, double prior_weight,
            double foot_weight = -1) {
  Stage s;
  s.steps = steps;
  s.ddim_steps = k;
  s.learning_rate = lr;
  s.warmup = warmup;
  s.decay = decay;
  s.weights = {{kLikelihood, prior_weight},
               {kFoot, foot_weight >= 0 ? foot_weight : prior_weight},
               {kFootHeight, prior_weight},
               {kClose, 1},
               {kDecorrelation, 1},
               {kOrientation, 1},
               {kContact, 1},
               {kPenetration, 1}};
  return s;
}

}  // namespace

Schedule paper_schedule() {
  return {"paper", {stage(800, 10, 4e-2, 30, 50, 0.5), stage(800, 10, 1e-2, 100, 100, 0.1)}, 0};
}

Schedule fast_schedule() {
  // 1/50 of the paper's network passes: (800 + 800) x 10 = 16,000 against (80 + 80) x 2 = 320.
  // Chosen on the validation split's VR task over 2 x 40 at K = 4 and 2 x 160 at K = 1 (README).
  // The second stage also weights the joints' jerk at 100: without it the motion between the
  // tracked points was 6.9x as jerky as the capture (validation, 8 windows); at 100 it is 1.7x,
  // the tracked points 1.11 cm against 1.03 and the lower body level. Smoothing the first stage
  // too cost tracking and legs for little less jitter (README, "Smoothness").
  // The foot-skating term is a mean square velocity in m^2 a frame^2: a foot sliding at 0.5 m/s
  // scores 3e-4 where a tracked point 2 cm off scores 0.02, so at the paper's 0.5 and 0.1 it
  // weighed nothing and bodies that only their hands steer slid their feet (objects 27%). At
  // 100 in both stages the validation VR task skated 0.3% (3.7%) for the same errors, and a
  // single wrist 3.8% (12.8%) for 1 cm more on the legs; 300 lost the tracked points (README,
  // "Feet that slide under DNO").
  Stage refine = stage(80, 2, 1e-2, 10, 20, 0.1, kFastFootWeight);
  refine.weights[kSmoothness] = 100;
  return {"fast", {stage(80, 2, 4e-2, 5, 20, 0.5, kFastFootWeight), refine}, 0};
}

Schedule plans_schedule() {
  // `fast` without the smoothness term: with no tracked feet a plan's body otherwise sways. The
  // foot weight was 5 (chosen over 2 and 0.5/0.1 on half of the plan library); 100, fast's,
  // met as many plans on that half (9 of 12) and took its skating from 1.4% to 0.1% (README).
  return {"plans",
          {stage(80, 2, 4e-2, 5, 20, 0.5, kFastFootWeight),
           stage(80, 2, 1e-2, 10, 20, 0.1, kFastFootWeight)},
          0};
}

Result<Schedule> schedule(const std::string& name_or_file) {
  if (name_or_file == "paper") return paper_schedule();
  if (name_or_file == "fast") return fast_schedule();
  if (name_or_file == "plans") return plans_schedule();
  std::ifstream in(name_or_file);
  if (!in)
    return Status::error(
        ErrorCode::kNotFound,
        cat("schedule '", name_or_file, "': not paper, fast, plans, nor a readable file"));
  // Every key is known and every weight names an objective: a misspelt weight would silently
  // turn its objective off.
  auto unknown = [&](const nlohmann::json& object, std::initializer_list<std::string_view> known,
                     const std::string& where) -> Status {
    if (!object.is_object())
      return Status::error(ErrorCode::kParseError,
                           cat(name_or_file, ": ", where, " is not an object"));
    for (const auto& [key, value] : object.items()) {
      if (std::find(known.begin(), known.end(), key) != known.end()) continue;
      std::string list;
      for (const auto& k : known) list += cat(list.empty() ? "" : ", ", k);
      return Status::error(ErrorCode::kInvalidArgument,
                           cat(name_or_file, ": unknown key '", where.empty() ? "" : where + ".",
                               key, "' (expected ", list, ")"));
    }
    return ok_status();
  };
  try {
    const auto j = nlohmann::json::parse(in);
    FUSION_RETURN_IF_ERROR(unknown(j, {"name", "tolerance", "bf16", "stages"}, ""));
    Schedule s;
    s.name = j.value("name", name_or_file);
    s.tolerance = j.value("tolerance", 0.0);
    s.bf16 = j.value("bf16", false);
    for (const auto& js : j.at("stages")) {
      FUSION_RETURN_IF_ERROR(unknown(js,
                                     {"steps", "ddim_steps", "learning_rate", "beta1", "beta2",
                                      "warmup", "start_t", "decay", "bf16", "weights"},
                                     cat("stages[", s.stages.size(), "]")));
      Stage st;
      st.steps = js.at("steps").get<int>();
      st.ddim_steps = js.at("ddim_steps").get<int>();
      st.learning_rate = js.at("learning_rate").get<double>();
      st.beta1 = js.value("beta1", st.beta1);
      st.beta2 = js.value("beta2", st.beta2);
      st.warmup = js.value("warmup", 0);
      st.start_t = js.value("start_t", -1);
      st.decay = js.value("decay", 0);
      if (js.contains("bf16")) st.bf16 = js.at("bf16").get<bool>();
      st.weights = js.at("weights").get<std::map<std::string, double>>();
      for (const auto& [weight, value] : st.weights) {
        if (std::find_if(std::begin(kObjectiveNames), std::end(kObjectiveNames),
                         [&](const char* n) { return weight == n; }) == std::end(kObjectiveNames))
          return Status::error(
              ErrorCode::kInvalidArgument,
              cat(name_or_file, ": stages[", s.stages.size(), "].weights.", weight,
                  ": no objective of that name (", closest_names(weight, kObjectiveNames), "?)"));
      }
      if (st.steps < 1 || st.ddim_steps < 1 || st.ddim_steps > diffusion::kDiffusionSteps)
        return Status::error(ErrorCode::kInvalidArgument,
                             cat(name_or_file, ": a stage needs steps >= 1 and ddim_steps in 1..",
                                 diffusion::kDiffusionSteps));
      if (!(st.beta1 >= 0 && st.beta1 < 1 && st.beta2 >= 0 && st.beta2 < 1))
        return Status::error(
            ErrorCode::kInvalidArgument,
            cat(name_or_file, ": stages[", s.stages.size(), "]: beta1 and beta2 in [0, 1)"));
      s.stages.push_back(st);
    }
    if (s.stages.empty())
      return Status::error(ErrorCode::kInvalidArgument, cat(name_or_file, ": no stages"));
    return s;
  } catch (const nlohmann::json::exception& e) {
    return Status::error(ErrorCode::kParseError, cat(name_or_file, ": ", e.what()));
  }
}

Evaluation evaluate(const diffusion::Prior& prior, const body::TorchBody& body, const at::Tensor& z,
                    int ddim_steps, bool sites, int start_t, const WarmStart* warm, bool bf16) {
  static const diffusion::NoiseSchedule kSchedule;
  Evaluation e;
  e.z = z;
  at::Tensor x0;
  at::autocast::set_cpu_enabled(bf16);
  at::autocast::set_autocast_cpu_dtype(at::kBFloat16);
  if (warm != nullptr) {
    const at::Tensor x_t = kSchedule.add_noise(warm->x0, z, warm->levels);
    x0 = diffusion::ddim_sample_levels(*prior.denoiser, kSchedule, x_t, warm->levels, ddim_steps);
  } else {
    x0 = diffusion::ddim_sample(*prior.denoiser, kSchedule, z, {ddim_steps, false, start_t});
  }
  if (bf16) {
    at::autocast::set_cpu_enabled(false);
    at::autocast::clear_cache();
    x0 = x0.to(torch::kFloat);
  }
  e.features = x0 * prior.std + prior.mean;
  e.decoded = motion::decode_canonical(body, e.features);
  if (sites) e.sites = body::site_positions(body, e.decoded.fk);
  return e;
}

DnoResult optimize(const diffusion::Prior& prior, const body::TorchBody& body, const Task& task,
                   const at::Tensor& z0, const Schedule& schedule, const WarmStart* warm,
                   AdamMoments* moments) {
  FUSION_CHECK(moments == nullptr || schedule.stages.size() == 1,
               "optimize: Adam's moments are carried through one stage");
  if (moments != nullptr && moments->m.defined()) {
    const std::vector<int64_t> counts = {z0.size(0), z0.size(1), 1};
    FUSION_CHECK(moments->v.defined() && moments->steps.defined() &&
                     moments->m.sizes() == z0.sizes() && moments->v.sizes() == z0.sizes() &&
                     moments->steps.sizes() == at::IntArrayRef(counts),
                 "optimize: Adam's moments (B, N, D) like z, and their counts (B, N, 1)");
  }
  bool sites = false;
  for (const auto& o : task) sites = sites || o->needs_sites();
  DnoResult result;
  at::Tensor best = z0.detach().clone(), best_features;
  double best_loss = std::numeric_limits<double>::infinity();
  // Adam (torch::optim::Adam's, its update written out so that its moments and counts can be
  // carried frame by frame). The moments handed back are the best evaluation's, the ones its
  // noise was reached with.
  constexpr double kEpsilon = 1e-8;
  for (const Stage& st : schedule.stages) {
    at::Tensor z = best.clone().requires_grad_(true);
    at::Tensor m, v, count;
    AdamMoments best_moments;
    {
      torch::NoGradGuard guard;
      const bool carried = moments != nullptr && moments->m.defined();
      m = carried ? moments->m.clone() : at::zeros_like(best);
      v = carried ? moments->v.clone() : at::zeros_like(best);
      count = carried ? moments->steps.clone()
                      : at::zeros({best.size(0), best.size(1), 1}, best.options());
    }
    best_loss = std::numeric_limits<double>::infinity();  // each stage judges by its own weights
    // steps + 1 evaluations: the last one scores the final update and takes no gradient.
    for (int step = 0; step <= st.steps; ++step) {
      const bool last = step == st.steps;
      std::optional<torch::NoGradGuard> no_grad;
      if (last) no_grad.emplace();
      const Evaluation e =
          evaluate(prior, body, z, st.ddim_steps, sites, st.start_t, warm, schedule.stage_bf16(st));
      at::Tensor loss = torch::zeros({}, z.options());
      for (const auto& o : task) {
        const auto w = st.weights.find(o->name());
        if (w == st.weights.end() || w->second == 0) continue;
        loss = loss + w->second * o->loss(e);
      }
      const double value = loss.item<double>();
      result.losses.push_back(value);
      if (value < best_loss) {
        best_loss = value;
        best = z.detach().clone();
        best_features = e.features.detach();
        if (moments != nullptr) best_moments = {m.clone(), v.clone(), count.clone()};
      }
      if (last || (schedule.tolerance > 0 && value < schedule.tolerance)) break;
      if (!loss.requires_grad()) break;  // the stage weights none of the task's objectives
      ++result.steps;
      if (z.grad().defined()) z.mutable_grad().zero_();
      loss.backward();
      torch::NoGradGuard guard;
      at::Tensor g = z.grad();
      // Unit gradient per window.
      g.div_(g.flatten(1).norm(2, 1).clamp_min(1e-12).view({-1, 1, 1}));
      count.add_(1);
      m.mul_(st.beta1).add_(g, 1 - st.beta1);
      v.mul_(st.beta2).addcmul_(g, g, 1 - st.beta2);
      // In double, as torch's scalar corrections are: 1 - 0.999 in float is off by 1e-5.
      const at::Tensor steps = count.to(at::kDouble);
      const at::Tensor bias1 = (1 - at::pow(st.beta1, steps)).to(m.scalar_type());
      const at::Tensor bias2 = (1 - at::pow(st.beta2, steps)).to(m.scalar_type());
      const at::Tensor denominator = (v.sqrt() / bias2.sqrt()).add_(kEpsilon);
      z.sub_(learning_rate(st, step) * (m / bias1) / denominator);
    }
    if (moments != nullptr) *moments = std::move(best_moments);
    if (schedule.tolerance > 0 && best_loss < schedule.tolerance) break;
  }
  result.z = best;
  result.features = best_features;
  return result;
}

}  // namespace fusion::dno
