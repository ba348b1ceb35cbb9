// fusion-eval: the paper's keypoint-tracking evaluation on a prepared split.
//
//   fusion-eval --model FILE --data DIR --split test --task TASK --method METHOD
//               [--max-windows N | --window I] [--batch B] [--seed S] [--schedule FILE]
//               [--precision fp32|bf16|mixed] --out report.json
//
// TASK: pelvis head left_wrist right_wrist left_foot right_foot all_joints fingertips vr.
// METHOD: ik (no prior: per-frame damped least squares), sequential (the paper's ablation: hands
// from the fingertips, then the body from the resulting wrists; paper schedule unless
// --schedule), paper, fast (DNO schedules; --schedule FILE replaces the method's).
// The JSON report accumulates: an existing report.json keeps its other task/method entries;
// report.md next to it is rewritten from the whole report as the paper's Table 1. Each method's
// entry also lists every window's figures ("per_window", by its row in DIR/<split>_windows.csv),
// and report.md names the worst.
#include <torch/torch.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "body/body_model.h"
#include "body/kinematics_torch.h"
#include "body/skeleton.h"
#include "core/flags.h"
#include "core/strings.h"
#include "data/dataset.h"
#include "diffusion/trainer.h"
#include "dno/ik.h"
#include "dno/optimizer.h"
#include "dno/tasks.h"
#include "motion/features.h"
#include "motion/metrics.h"

namespace fs = std::filesystem;
using namespace fusion;
using nlohmann::json;

namespace {

constexpr const char* kSynopsis[] = {
    "--model FILE --data DIR --task TASK --method ik|sequential|paper|fast --out report.json "
    "[flags]"};
constexpr Flag kFlags[] = {
    {"--model", "FILE", "the prior (fusion-train --export)", true},
    {"--data", "DIR", "a prepared dataset (fusion-data prepare)", true},
    {"--split", "NAME", "its split to evaluate on (default test)"},
    {"--task", "TASK",
     "what is tracked: vr, fingertips, all_joints, pelvis, head, left_wrist, right_wrist, "
     "left_foot or right_foot",
     true},
    {"--method", "METHOD", "ik, sequential, paper or fast", true},
    {"--max-windows", "N", "at most this many windows (default all)"},
    {"--window", "I", "only window I of the split (a report's per_window \"window\")"},
    {"--batch", "B", "windows optimised together"},
    {"--seed", "S", "of the initial noise"},
    {"--schedule", "FILE", "a DNO schedule in JSON instead of the method's"},
    {"--precision", "fp32|bf16|mixed",
     "of the denoiser's passes (mixed: bf16 but the last stage's)"},
    {"--out", "FILE", "the report (JSON)", true},
};

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Under a task's table, each method's worst window by its tracked points' error (reports
// written before the per-window list have none).
std::string worst_windows(const json& methods) {
  std::string md;
  for (const auto& [method, m] : methods.items()) {
    const auto it = m.find("per_window");
    if (it == m.end() || !it->is_array() || it->empty()) continue;
    const json* worst = &it->front();
    for (const json& w : *it)
      if (w.value("avg_error_cm", 0.0) > worst->value("avg_error_cm", 0.0)) worst = &w;
    char line[200];
    std::snprintf(line, sizeof line,
                  "- %s: worst window %lld, avg error %.3g cm, lower %.3g cm, jitter %.3g\n",
                  method.c_str(), static_cast<long long>(worst->value("window", int64_t{-1})),
                  worst->value("avg_error_cm", 0.0), worst->value("mpjpe_lower_cm", 0.0),
                  worst->value("jitter", 0.0));
    md += line;
  }
  return md.empty() ? md : "\n" + md;
}

// The paper's Table 1 shape: one table per task, a row per method.
std::string markdown(const json& report) {
  static const std::vector<std::pair<const char*, const char*>> kColumns = {
      {"avg_error_cm", "avg err (cm)"},
      {"traj_err_50", "traj 50"},
      {"traj_err_10", "traj 10"},
      {"traj_err_5", "traj 5"},
      {"loc_err_50", "loc 50"},
      {"loc_err_10", "loc 10"},
      {"loc_err_5", "loc 5"},
      {"skating_ratio", "skating %"},
      {"mpjpe_cm", "MPJPE"},
      {"mpjpe_body_cm", "body"},
      {"mpjpe_lower_cm", "lower"},
      {"mpjpe_hands_cm", "hands"},
      {"mpjve_cm_s", "MPJVE"},
      {"jitter", "jitter"},
      {"capture_skating_ratio", "skating % (capture)"},
      {"capture_jitter", "jitter (capture)"},
      {"seconds_per_window", "s/window"},
      {"windows", "windows"}};
  std::string md =
      "# fusion-eval\n\nErrors in cm (velocity cm/s, jitter m/s^3); traj and loc "
      "columns are failure percentages at 50, 10, 5 cm.\n";
  for (const auto& [task, methods] : report["results"].items()) {
    md += cat("\n## ", task, "\n\n| method |");
    for (const auto& c : kColumns) md += cat(" ", c.second, " |");
    md += "\n|---|";
    for (size_t i = 0; i < kColumns.size(); ++i) md += "---|";
    md += "\n";
    for (const auto& [method, m] : methods.items()) {
      md += cat("| ", method, " |");
      for (const auto& c : kColumns) {
        char cell[32];
        std::snprintf(cell, sizeof cell, " %.3g |", m.value(c.first, 0.0));
        md += cell;
      }
      md += "\n";
    }
    md += worst_windows(methods);
  }
  return md;
}

// The IK-only baseline on every window of a batch: keypoints (count, N, 65, 3).
at::Tensor ik_positions(const body::BodyModel& model, const dno::TaskSpec& spec,
                        const motion::Decoded& truth) {
  const at::Tensor p = truth.fk.positions.contiguous(), r = truth.fk.rotations.contiguous();
  std::vector<at::Tensor> windows;
  for (int64_t b = 0; b < p.size(0); ++b) {
    std::vector<dno::IkFrameTargets> frames(static_cast<size_t>(p.size(1)));
    for (int64_t f = 0; f < p.size(1); ++f) {
      for (int k : spec.positions) {
        const at::Tensor v = p[b][f][k];
        frames[f].positions.emplace_back(v[0].item<float>(), v[1].item<float>(),
                                         v[2].item<float>());
      }
      for (int k : spec.orientations) {
        const at::Tensor m = r[b][f][k];
        Eigen::Matrix3f rot;
        for (int i = 0; i < 3; ++i)
          for (int j = 0; j < 3; ++j) rot(i, j) = m[i][j].item<float>();
        frames[f].rotations.push_back(rot);
      }
    }
    windows.push_back(body::keypoint_tensor(
        model, dno::solve_ik(model, {spec.positions, spec.orientations}, frames)));
  }
  return torch::stack(windows);
}

// A task's fingertip observations and the rest.
std::pair<dno::TaskSpec, dno::TaskSpec> split_fingertips(const dno::TaskSpec& spec) {
  dno::TaskSpec tips{spec.name + "/fingertips", {}, {}},
      rest{spec.name + "/body", {}, spec.orientations};
  for (int k : spec.positions) (k >= body::kNumJoints ? tips : rest).positions.push_back(k);
  return {tips, rest};
}

// The paper's sequential ablation: the hands first, from the fingertips alone; then the body
// from the other observations plus the wrists the first pass produced; the result keeps the
// body of the second pass and the finger rotations of the first.
at::Tensor sequential_features(const diffusion::Prior& prior, const body::TorchBody& body,
                               const dno::TaskSpec& spec, const motion::Decoded& truth,
                               const at::Tensor& z0, const dno::Schedule& schedule) {
  auto [tips, rest] = split_fingertips(spec);
  const at::Tensor hands =
      dno::optimize(prior, body, dno::make_task(tips, truth), z0, schedule).features;
  motion::Decoded with_wrists = truth;
  {
    torch::NoGradGuard no_grad;
    const motion::Decoded first = motion::decode_canonical(body, hands);
    with_wrists.fk.positions = truth.fk.positions.clone();
    for (int w : {body::kLeftWrist, body::kRightWrist}) {
      with_wrists.fk.positions.select(2, w).copy_(first.fk.positions.select(2, w));
      if (std::find(rest.positions.begin(), rest.positions.end(), w) == rest.positions.end())
        rest.positions.push_back(w);
    }
  }
  at::Tensor out =
      dno::optimize(prior, body, dno::make_task(rest, with_wrists), z0, schedule).features;
  // Finger joints' 6D rotations from the first pass.
  const int64_t first = motion::kLocalRotations + 6 * (body::kLeftIndex1 - 1);
  out.slice(-1, first, first + 6 * 2 * body::kNumHandJoints)
      .copy_(hands.slice(-1, first, first + 6 * 2 * body::kNumHandJoints));
  return out;
}

// How the keypoints are predicted: --method and, for all but ik, its DNO schedule.
struct Method {
  std::string name;         // --method
  bool ik = false;          // no prior: per-frame damped least squares
  bool sequential = false;  // the paper's ablation: the hands first, then the body
  dno::Schedule schedule;   // ik: the name alone; bf16 from --precision

  // The method's key in the report: the schedule's name, with "_bf16" added when every stage
  // ran in bf16 and "_mixed" when some did (--precision, or a schedule file's own stages).
  std::string report_entry() const {
    const std::string base = schedule.name == name ? name : schedule.name;
    size_t bf16 = 0;
    for (const dno::Stage& stage : schedule.stages) bf16 += schedule.stage_bf16(stage) ? 1 : 0;
    if (ik || bf16 == 0) return base;
    return base + (bf16 == schedule.stages.size() ? "_bf16" : "_mixed");
  }
};

// The method from --method, --schedule and --precision, checked against the task.
Result<Method> parse_method(const Flags& a, const dno::TaskSpec& spec) {
  Method m;
  m.name = a.get("--method");
  if (m.name != "paper" && m.name != "fast" && m.name != "ik" && m.name != "sequential" &&
      !a.has("--schedule"))
    return Status::error(ErrorCode::kInvalidArgument,
                         cat("unknown method '", m.name, "' (ik, sequential, paper, fast)"));
  m.sequential = m.name == "sequential";
  if (m.sequential && split_fingertips(spec).first.positions.empty()) {
    return Status::error(ErrorCode::kInvalidArgument,
                         cat("method 'sequential' needs a task that observes the fingertips ",
                             "(fingertips, vr), not '", spec.name, "'"));
  }
  m.ik = m.name == "ik";
  m.schedule = {m.name, {}, 0};
  if (m.ik) return m;
  FUSION_ASSIGN_OR_RETURN(m.schedule, dno::schedule(a.has("--schedule") ? a.get("--schedule")
                                                    : m.sequential      ? "paper"
                                                                        : m.name));
  if (m.sequential) m.schedule.name = "sequential";
  const std::string precision = a.get("--precision", "fp32");
  if (precision != "fp32" && precision != "bf16" && precision != "mixed")
    return Status::error(ErrorCode::kInvalidArgument,
                         cat("--precision '", precision, "': expected fp32, bf16 or mixed"));
  // mixed: every stage in bf16 but the last, which refines in FP32.
  m.schedule.bf16 = precision != "fp32";
  if (precision == "mixed") m.schedule.stages.back().bf16 = false;
  return m;
}

// What every batch is evaluated with.
struct Evaluation {
  const dno::TaskSpec& spec;
  const Method& method;
  const diffusion::Prior& prior;
  const body::BodyModel& model;
  const body::TorchBody& body;
};

// Windows order[start, start + count) of the split: (count, N, D) float features.
at::Tensor window_features(const data::Dataset& dataset, const data::Dataset::Split& split,
                           const at::Tensor& order, int64_t start, int64_t count) {
  std::vector<at::Tensor> rows;
  for (int64_t i = 0; i < count; ++i) {
    const int64_t w = order[start + i].item<int64_t>();
    rows.push_back(torch::from_blob(const_cast<float*>(dataset.window(split, w)),
                                    {dataset.frames(), dataset.feature_dim()})
                       .clone());
  }
  return torch::stack(rows);
}

motion::Decoded decode_truth(const body::TorchBody& body, const at::Tensor& features) {
  torch::NoGradGuard no_grad;
  return motion::decode_canonical(body, features);
}

// The method's keypoints for a batch, (count, N, 65, 3), from its true features (count, N, D)
// and their decoding. The DNO methods start from noise drawn from `noise_seed` alone.
at::Tensor predict(const Evaluation& ev, const at::Tensor& features, const motion::Decoded& truth,
                   uint64_t noise_seed) {
  if (ev.method.ik) return ik_positions(ev.model, ev.spec, truth);
  torch::manual_seed(noise_seed);
  const at::Tensor z0 = torch::randn(features.sizes());
  const at::Tensor predicted =
      ev.method.sequential
          ? sequential_features(ev.prior, ev.body, ev.spec, truth, z0, ev.method.schedule)
          : dno::optimize(ev.prior, ev.body, dno::make_task(ev.spec, truth), z0, ev.method.schedule)
                .features;
  torch::NoGradGuard no_grad;
  return motion::decode_canonical(ev.body, predicted).fk.positions;
}

// One window's figures by report key, shares in percent (whether its track fails, traj_err_*, is
// a window's yes or no: ErrorSums counts it).
std::map<std::string, double> window_figures(const motion::WindowErrors& e) {
  return {{"avg_error_cm", e.avg_error_cm},
          {"loc_err_50", 100 * e.loc_fail[0]},
          {"loc_err_10", 100 * e.loc_fail[1]},
          {"loc_err_5", 100 * e.loc_fail[2]},
          {"skating_ratio", 100 * e.skating_ratio},
          {"mpjpe_cm", e.mpjpe_cm},
          {"mpjpe_body_cm", e.mpjpe_body_cm},
          {"mpjpe_lower_cm", e.mpjpe_lower_cm},
          {"mpjpe_hands_cm", e.mpjpe_hands_cm},
          {"mpjve_cm_s", e.mpjve_cm_s},
          {"jitter", e.jitter}};
}

// The errors summed over the windows scored so far.
struct ErrorSums {
  std::map<std::string, double> sums;  // by report key; shares in percent
  double traj[3] = {0, 0, 0};          // 100 for each window whose track fails at 50, 10, 5 cm

  void add(const motion::WindowErrors& e) {
    for (const auto& [k, v] : window_figures(e)) sums[k] += v;
    for (int k = 0; k < 3; ++k) traj[k] += e.traj_fail[k] ? 100 : 0;
  }
  // The captured motion's own figures on the same window, (T, 65, 3): what the jitter and
  // skating targets are relative to.
  void add_capture(const at::Tensor& positions, double fps) {
    sums["capture_jitter"] += motion::jitter(positions.slice(1, 0, body::kNumJoints), fps);
    sums["capture_skating_ratio"] += 100 * motion::skating_ratio(positions, fps);
  }

  // The means over n windows, by report key.
  json means(int64_t n) const {
    json m;
    for (const auto& [k, v] : sums) m[k] = v / static_cast<double>(n);
    m["traj_err_50"] = traj[0] / n;
    m["traj_err_10"] = traj[1] / n;
    m["traj_err_5"] = traj[2] / n;
    return m;
  }
};

// One window's figures in the report's "per_window" list: `window` is its row in
// DIR/<split>_windows.csv (the take it comes from), so a failure can be found and replayed.
json window_entry(int64_t window, const motion::WindowErrors& e) {
  json entry(window_figures(e));
  entry["window"] = window;
  return entry;
}

// Every window of `order` predicted and scored, `batch` at a time, with a progress line after
// each batch: the report's figures for the method.
json evaluate(const Evaluation& ev, const data::Dataset& dataset, const data::Dataset::Split& split,
              const at::Tensor& order, int batch, int seed) {
  const int64_t n = order.size(0);
  ErrorSums sums;
  json per_window = json::array();
  const auto t0 = std::chrono::steady_clock::now();
  for (int64_t start = 0; start < n; start += batch) {
    const int64_t count = std::min<int64_t>(batch, n - start);
    const at::Tensor features = window_features(dataset, split, order, start, count);
    const motion::Decoded truth = decode_truth(ev.body, features);
    const at::Tensor predicted = predict(
        ev, features, truth, static_cast<uint64_t>(seed) * 1000003 + static_cast<uint64_t>(start));
    torch::NoGradGuard no_grad;
    for (int64_t i = 0; i < count; ++i) {
      const motion::WindowErrors e = motion::window_errors(predicted[i], truth.fk.positions[i],
                                                           ev.spec.positions, dataset.fps());
      sums.add(e);
      sums.add_capture(truth.fk.positions[i], dataset.fps());
      per_window.push_back(window_entry(order[start + i].item<int64_t>(), e));
    }
    const double elapsed = seconds_since(t0);
    const int64_t done = start + count;
    std::fprintf(stderr, "fusion-eval %s/%s: %lld/%lld windows, %.1f s/window, ETA %.0f s\n",
                 ev.spec.name.c_str(), ev.method.name.c_str(), static_cast<long long>(done),
                 static_cast<long long>(n), elapsed / done, elapsed / done * (n - done));
  }
  json m = sums.means(n);
  m["seconds_per_window"] = seconds_since(t0) / n;
  m["windows"] = n;
  m["per_window"] = per_window;
  return m;
}

// What the report records of the run besides its figures.
struct ReportEntry {
  std::string task, method;  // the results' keys
  std::string model, data, split;
  int64_t model_step = 0;
};

// Adds the entry to the report at `out`, keeping its other task/method entries, and rewrites the
// Markdown table next to it from the whole report.
Status write_report(const std::string& out, const ReportEntry& entry, const json& figures) {
  json report = json::object();
  if (std::ifstream in(out); in) report = json::parse(in, nullptr, false);
  if (!report.is_object() || !report.contains("results")) report = {{"results", json::object()}};
  report["results"][entry.task][entry.method] = figures;
  report["model"] = entry.model;
  report["model_step"] = entry.model_step;
  report["data"] = entry.data;
  report["split"] = entry.split;
  std::error_code ec;
  if (!fs::path(out).parent_path().empty()) fs::create_directories(fs::path(out).parent_path(), ec);
  const std::string md_path =
      (fs::path(out).parent_path() / (fs::path(out).stem().string() + ".md")).string();
  std::ofstream json_file(out), md_file(md_path);
  json_file << report.dump(2) << "\n";
  md_file << markdown(report);
  if (!json_file || !md_file)
    return Status::error(ErrorCode::kIoError, cat("'", out, "': cannot write the report"));
  return ok_status();
}

Status run(const Flags& a) {
  // The task, the method and the prior.
  FUSION_ASSIGN_OR_RETURN(const dno::TaskSpec spec, dno::task_spec(a.get("--task")));
  FUSION_ASSIGN_OR_RETURN(const Method method, parse_method(a, spec));
  FUSION_ASSIGN_OR_RETURN(const diffusion::Prior prior, diffusion::load_prior(a.get("--model")));

  // The windows: an even spread over the split, the same for every method.
  FUSION_ASSIGN_OR_RETURN(const data::Dataset dataset, data::Dataset::open(a.get("--data")));
  const std::string split_name = a.has("--split") ? a.get("--split") : "test";
  FUSION_ASSIGN_OR_RETURN(const data::Dataset::Split* split, dataset.split(split_name));
  if (split->windows == 0)
    return Status::error(ErrorCode::kFailedPrecondition,
                         cat(a.get("--data"), ": split '", split_name, "' is empty"));
  FUSION_ASSIGN_OR_RETURN(const int max_windows,
                          a.positive("--max-windows", static_cast<int>(split->windows)));
  FUSION_ASSIGN_OR_RETURN(const int batch, a.positive("--batch", 8));
  FUSION_ASSIGN_OR_RETURN(const int seed, a.positive("--seed", 1));
  int64_t n = std::min<int64_t>(max_windows, split->windows);
  at::Tensor order =
      torch::linspace(0, static_cast<double>(split->windows - 1), n).to(torch::kLong);
  if (a.has("--window")) {
    if (a.has("--max-windows"))
      return Status::error(ErrorCode::kInvalidArgument,
                           "--window and --max-windows exclude each other");
    FUSION_ASSIGN_OR_RETURN(const double window, a.number("--window", 0));
    if (window != std::floor(window) || window >= static_cast<double>(split->windows))
      return Status::error(ErrorCode::kInvalidArgument,
                           cat("--window ", a.get("--window"), ": not a window of split '",
                               split_name, "' (0 to ", split->windows - 1, ")"));
    n = 1;
    order = torch::tensor({static_cast<int64_t>(window)});
  }

  // Every window predicted and scored.
  const auto model = body::BodyModel::default_body();
  const body::TorchBody body(*model);
  const json figures =
      evaluate({spec, method, prior, *model, body}, dataset, *split, order, batch, seed);

  // The report, and its headline on stdout.
  const std::string out = a.get("--out");
  FUSION_RETURN_IF_ERROR(write_report(
      out,
      {spec.name, method.report_entry(), a.get("--model"), a.get("--data"), split_name, prior.step},
      figures));
  std::printf(
      "%s/%s over %lld windows: avg error %.2f cm, MPJPE %.2f cm, skating %.2f%%, %.2f s/window\n",
      spec.name.c_str(), method.name.c_str(), static_cast<long long>(n),
      figures.at("avg_error_cm").get<double>(), figures.at("mpjpe_cm").get<double>(),
      figures.at("skating_ratio").get<double>(), figures.at("seconds_per_window").get<double>());
  return ok_status();
}

}  // namespace

int main(int argc, char** argv) {
  return run_tool("fusion-eval", kSynopsis, kFlags, argc, argv, run);
}
