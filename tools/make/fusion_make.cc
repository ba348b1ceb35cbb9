// fusion-make: motion from a self-contact plan (paper, section 4), by DNO on the prior.
//
//   fusion-make --model FILE --plan FILE.json|DIR [--schedule plans|fast|paper|FILE] [--seed S]
//               --out DIR
//   fusion-make --model FILE --instruction "clap twice" --out DIR   (a language model plans it:
//               FUSION_LLM_URL, FUSION_LLM_MODEL, FUSION_LLM_API_KEY; the plan is saved too)
//   fusion-make --model FILE --object SESSION|DIR [--windows N] [--grasp-frame F] --out DIR
//               (object interaction on ManipNet sessions, scored against their captured hands)
//   fusion-make --model FILE --object FILE.bvh|FILE.json --grasp FILE.json [--units-m U]
//               [--start-frame S] --out DIR
//   fusion-make --list-sites
//
// For each plan: DIR/<name>.bvh (SMPL-X skeleton), DIR/<name>.npz (AMASS-style) and a row of
// DIR/report.json / report.md: the contact distance at the planned frames (mean and max, cm) and
// the foot-skating ratio, with the targets of the applications issue (<= 1 cm, <= 6%).
#include <torch/torch.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "body/body_model.h"
#include "core/flags.h"
#include "core/rotation.h"
#include "core/strings.h"
#include "data/amass.h"
#include "data/bvh_export.h"
#include "data/from_motion.h"
#include "diffusion/trainer.h"
#include "dno/contact_plan.h"
#include "dno/optimizer.h"
#include "make.h"
#include "motion/features.h"
#include "motion/metrics.h"
#include "protocol/record.h"
#include "service/planner/planner.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace fusion::tools {
namespace {

constexpr const char* kSynopsis[] = {
    "--model FILE --plan FILE.json|DIR [--schedule plans|fast|paper|FILE] [--seed S] --out DIR",
    "--model FILE --instruction TEXT --out DIR",
    "--model FILE --object SESSION|DIR [--windows N] [--grasp-frame F] --out DIR",
    "--model FILE --object FILE.bvh|FILE.json --grasp FILE.json [--units-m U] [--start-frame S] "
    "--out DIR",
    "--list-sites"};
constexpr Flag kFlags[] = {
    {"--model", "FILE", "the prior (fusion-train --export)"},
    {"--plan", "FILE.json|DIR", "a self-contact plan, or a folder of them"},
    {"--instruction", "TEXT", "a plan from a language model (FUSION_PLANNER_URL)"},
    {"--schedule", "NAME|FILE", "plans, fast, paper or a JSON DNO schedule"},
    {"--seed", "S", "of the initial noise"},
    {"--out", "DIR", "where the motion goes (BVH, .npz, a recording)"},
    {"--list-sites", nullptr, "print the contact sites plans can name"},
    {"--object", "WHAT", "a ManipNet session or folder, or an object trajectory file"},
    {"--grasp", "FILE.json", "the grasp for an object trajectory"},
    {"--windows", "N", "object windows to make"},
    {"--grasp-frame", "F", "the frame the grasp is taken from"},
    {"--units-m", "U", "metres per unit of the object file"},
    {"--start-frame", "S", "the object file's first frame"},
};

}  // namespace

data::Sequence sequence_of(const motion::Decoded& d, const std::string& name, double fps) {
  data::Sequence s = data::sequence_of(d.motion, 0, name, fps);
  s.source = "fusion-make";
  return s;
}

Status write_motion(const data::Sequence& seq, const body::BodyModel& model,
                    const std::string& dir) {
  FUSION_RETURN_IF_ERROR(data::write_smplx_bvh(seq, model, cat(dir, "/", seq.name, ".bvh")));
  return data::write_amass(seq, cat(dir, "/", seq.name, ".npz"));
}

Status write_preview(const data::Sequence& seq, const at::Tensor& positions,
                     const std::vector<std::vector<Eigen::Vector3f>>& targets,
                     const std::string& dir) {
  FUSION_ASSIGN_OR_RETURN(protocol::RecordWriter out,
                          protocol::RecordWriter::open(cat(dir, "/", seq.name, ".fsnrec")));
  const at::Tensor p = positions.to(at::kFloat).contiguous();
  auto k = p.accessor<float, 3>();
  for (size_t f = 0; f < seq.frames.size(); ++f) {
    const body::Pose& pose = seq.frames[f];
    protocol::PoseFrame frame;
    frame.session = seq.name;
    frame.timestamp_us =
        static_cast<uint64_t>(std::llround(1e6 * static_cast<double>(f) / seq.fps));
    frame.sequence = static_cast<uint32_t>(f);
    frame.translation = pose.translation;
    protocol::set_joint_axis_angles(pose.axis_angle, &frame);
    const int64_t fi = static_cast<int64_t>(f);
    for (int j = 0; j < body::kNumKeypoints; ++j)
      frame.joints.push_back({k[fi][j][0], k[fi][j][1], k[fi][j][2]});
    if (f < targets.size()) frame.targets.assign(targets[f].begin(), targets[f].end());
    FUSION_RETURN_IF_ERROR(out.write(frame.timestamp_us, protocol::Message(std::move(frame))));
  }
  return ok_status();
}

namespace {

Status run(const Flags& a) {
  const auto model = body::BodyModel::default_body();
  if (a.has("--list-sites")) {
    for (const auto& s : model->contact_sites()) std::printf("%s\n", s.name.c_str());
    return ok_status();
  }
  for (const char* required : {"--model", "--out"})
    if (!a.has(required))
      return Status::error(ErrorCode::kInvalidArgument, cat(required, " is required"));
  if (a.has("--object")) {
    if (a.has("--plan") || a.has("--instruction"))
      return Status::error(ErrorCode::kInvalidArgument,
                           "give one of --plan, --instruction or --object");
    return run_objects(a);
  }
  if (a.has("--plan") == a.has("--instruction"))
    return Status::error(ErrorCode::kInvalidArgument, "give --plan, --instruction or --object");
  std::vector<dno::ContactPlan> plans;
  const std::string plan_path = a.get("--plan");
  if (a.has("--instruction")) {
    FUSION_ASSIGN_OR_RETURN(auto examples, dno::load_contact_plans(FUSION_CONTACT_PLANS, *model));
    const planner::Planner p(planner::planner_config_from_env(), model, std::move(examples));
    FUSION_ASSIGN_OR_RETURN(dno::ContactPlan plan, p.plan(a.get("--instruction")));
    fs::create_directories(a.get("--out"));
    std::ofstream(cat(a.get("--out"), "/", plan.name, ".plan.json"))
        << dno::contact_plan_json(plan) << "\n";
    plans.push_back(std::move(plan));
  } else if (fs::is_directory(plan_path)) {
    FUSION_ASSIGN_OR_RETURN(plans, dno::load_contact_plans(plan_path, *model));
  } else {
    FUSION_ASSIGN_OR_RETURN(dno::ContactPlan p, dno::load_contact_plan(plan_path, *model));
    plans.push_back(std::move(p));
  }
  FUSION_ASSIGN_OR_RETURN(const dno::Schedule schedule,
                          dno::schedule(a.has("--schedule") ? a.get("--schedule") : "plans"));
  FUSION_ASSIGN_OR_RETURN(const int seed, a.positive("--seed", 1));
  FUSION_ASSIGN_OR_RETURN(const diffusion::Prior prior, diffusion::load_prior(a.get("--model")));
  const body::TorchBody tb(*model);
  const std::string out = a.get("--out");
  fs::create_directories(out);
  constexpr double kFps = 30;
  json report = {
      {"model", a.get("--model")}, {"schedule", schedule.name}, {"plans", json::array()}};
  std::string md = cat("| plan | instruction | contact mean cm | contact max cm | skating % | ",
                       "s | targets (<= 1 cm, <= 6%) |\n|---|---|---|---|---|---|---|\n");
  for (const dno::ContactPlan& plan : plans) {
    const int frames = static_cast<int>(std::lround(plan.duration_s * kFps));
    const auto t0 = std::chrono::steady_clock::now();
    torch::manual_seed(static_cast<uint64_t>(seed));
    const at::Tensor z0 = torch::randn({1, frames, motion::kFeatureDim});
    const dno::DnoResult r =
        dno::optimize(prior, tb, dno::contact_task(plan, *model, kFps, frames), z0, schedule);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    torch::NoGradGuard no_grad;
    const motion::Decoded d = motion::decode_canonical(tb, r.features);
    const at::Tensor sites = body::site_positions(tb, d.fk)[0];  // (N, S, 3)
    double sum = 0, worst = 0;
    const auto pairs = dno::contact_pairs(plan, *model, kFps, frames);
    for (const dno::ContactPair& p : pairs) {
      const double dist = (sites[p.frame][p.a] - sites[p.frame][p.b]).norm().item<double>() * 100;
      sum += dist;
      worst = std::max(worst, dist);
    }
    const double mean = pairs.empty() ? 0 : sum / static_cast<double>(pairs.size());
    const double skating = 100 * motion::skating_ratio(d.fk.positions[0], kFps);
    const data::Sequence seq = sequence_of(d, plan.name, kFps);
    FUSION_RETURN_IF_ERROR(write_motion(seq, *model, out));
    std::vector<std::vector<Eigen::Vector3f>> marked(static_cast<size_t>(frames));
    for (const dno::ContactPair& p : pairs)
      for (int site : {p.a, p.b}) {
        const at::Tensor x = sites[p.frame][site];
        marked[static_cast<size_t>(p.frame)].emplace_back(x[0].item<float>(), x[1].item<float>(),
                                                          x[2].item<float>());
      }
    FUSION_RETURN_IF_ERROR(write_preview(seq, d.fk.positions[0], marked, out));
    const bool met = mean <= 1.0 && skating <= 6.0;
    report["plans"].push_back({{"name", plan.name},
                               {"instruction", plan.instruction},
                               {"contact_mean_cm", mean},
                               {"contact_max_cm", worst},
                               {"skating_ratio", skating},
                               {"seconds", seconds},
                               {"targets_met", met}});
    char row[512];
    std::snprintf(row, sizeof row, "| %s | %s | %.2f | %.2f | %.1f | %.1f | %s |\n",
                  plan.name.c_str(), plan.instruction.c_str(), mean, worst, skating, seconds,
                  met ? "met" : "missed");
    md += row;
    std::fprintf(stderr, "fusion-make %s: contact %.2f cm (max %.2f), skating %.1f%%, %.1f s\n",
                 plan.name.c_str(), mean, worst, skating, seconds);
  }
  std::ofstream(cat(out, "/report.json")) << report.dump(2) << "\n";
  std::ofstream(cat(out, "/report.md")) << md;
  std::printf("%s", md.c_str());
  return ok_status();
}

}  // namespace
}  // namespace fusion::tools

int main(int argc, char** argv) {
  using namespace fusion::tools;
  return fusion::run_tool("fusion-make", kSynopsis, kFlags, argc, argv, run);
}
