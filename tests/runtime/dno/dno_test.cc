#include <gtest/gtest.h>
#include <torch/torch.h>

#include <fstream>

#include "body/body_model.h"
#include "core/rotation_torch.h"
#include "diffusion/config.h"
#include "dno/objectives.h"
#include "dno/optimizer.h"
#include "dno/tasks.h"
#include "motion/features.h"
#include "support/temp_dir.h"
#include "support/test_prior.h"

namespace fusion::dno {
namespace {

using namespace body;

const BodyModel& model() { return *BodyModel::default_body(); }

// Features of a smooth random motion in float64, walking forward, feet near the floor.
at::Tensor smooth_features(const TorchBody& tb, int frames) {
  torch::manual_seed(4);
  const auto t = torch::linspace(0, 1, frames, torch::kDouble).view({frames, 1, 1});
  const auto aa = 0.3 * torch::sin(6.0 * t + torch::rand({1, kNumJoints, 3}, torch::kDouble) * 6);
  auto trans = torch::zeros({frames, 3}, torch::kDouble);
  trans.select(1, 1).fill_(0.95);
  trans.select(1, 2).copy_(torch::linspace(0, 1, frames, torch::kDouble));
  const motion::WorldMotion m{trans, axis_angle_to_matrix(aa)};
  at::Tensor f = motion::encode(tb, m).features.unsqueeze(0).contiguous();
  // Contacts strictly inside (0, 1), where their clamp is smooth.
  f.slice(-1, motion::kContacts, motion::kContacts + 4).uniform_(0.2, 0.8);
  return f;
}

Evaluation evaluation_of(const TorchBody& tb, const at::Tensor& z, const at::Tensor& features) {
  Evaluation e;
  e.z = z;
  e.features = features;
  e.decoded = motion::decode_canonical(tb, features);
  e.sites = site_positions(tb, e.decoded.fk);
  return e;
}

// Central differences of `objective` at a few entries of the features and z.
void expect_gradient_matches(const Objective& objective, const TorchBody& tb) {
  const int frames = 12;
  const at::Tensor f0 = smooth_features(tb, frames).contiguous();
  const at::Tensor z0 = torch::randn({1, frames, motion::kFeatureDim}, torch::kDouble);
  at::Tensor f = f0.clone().requires_grad_(true), z = z0.clone().requires_grad_(true);
  const at::Tensor loss = objective.loss(evaluation_of(tb, z, f));
  ASSERT_TRUE(std::isfinite(loss.item<double>())) << objective.name();
  const auto grads = torch::autograd::grad({loss}, {f, z}, {}, false, false, true);
  torch::NoGradGuard no_grad;
  const double h = 1e-6;
  for (int which = 0; which < 2; ++which) {
    const at::Tensor base = which == 0 ? f0 : z0;
    if (!grads[which].defined()) continue;
    for (int64_t i : {5, 20, 100, 300, 340, 505, 700, 2000, 4000}) {
      at::Tensor plus = base.clone(), minus = base.clone();
      plus.view(-1)[i] += h;
      minus.view(-1)[i] -= h;
      auto value = [&](const at::Tensor& x) {
        return objective.loss(which == 0 ? evaluation_of(tb, z0, x) : evaluation_of(tb, x, f0))
            .item<double>();
      };
      const double fd = (value(plus) - value(minus)) / (2 * h);
      const double g = grads[which].reshape(-1)[i].item<double>();
      EXPECT_NEAR(g, fd, 1e-5 + 1e-4 * std::abs(fd)) << objective.name() << " entry " << i;
    }
  }
}

TEST(ObjectivesTest, GradientsMatchFiniteDifferences) {
  const TorchBody tb(model(), torch::kDouble);
  const int frames = 12;
  const at::Tensor targets = torch::randn({1, frames, 3, 3}, torch::kDouble) * 0.3;
  const at::Tensor mask = torch::ones({1, frames, 3}, torch::kDouble);
  const std::vector<Point> points = {{Point::kKeypoint, kHead},
                                     {Point::kKeypoint, kRightIndexTip},
                                     {Point::kSite, model().find_site("right_palm")}};
  const at::Tensor rotations =
      axis_angle_to_matrix(torch::randn({1, frames, 2, 3}, torch::kDouble) * 0.5);
  const std::vector<std::shared_ptr<const Objective>> all = {
      likelihood(),
      decorrelation(),
      foot_skating(),
      foot_height(),
      smoothness(),
      close(points, targets, mask),
      orientation({kHead, kLeftWrist}, rotations, torch::ones({1, frames, 2}, torch::kDouble)),
      contact({{model().find_site("right_palm"), model().find_site("left_knee"), 3}}),
      penetration(model()),
  };
  for (const auto& o : all) expect_gradient_matches(*o, tb);
}

TEST(ObjectivesTest, DecorrelationIsLowForWhiteNoiseAndHighForSmoothNoise) {
  torch::manual_seed(5);
  Evaluation white, smooth;
  white.z = torch::randn({4, 128, 64});
  smooth.z = at::avg_pool1d(torch::randn({4, 64, 128 + 15}), 16, 1).transpose(1, 2) * 4;
  const double w = decorrelation()->loss(white).item<double>();
  const double s = decorrelation()->loss(smooth).item<double>();
  EXPECT_LT(w, 0.05);
  EXPECT_GT(s, 20 * w);
}

TEST(ObjectivesTest, SmoothnessIsZeroUnderConstantAccelerationAndGrowsWithJitter) {
  torch::manual_seed(6);
  const int frames = 16;
  const at::Tensor t = torch::arange(frames, torch::kDouble).view({1, frames, 1, 1});
  const at::Tensor a = torch::randn({1, 1, kNumKeypoints, 3}, torch::kDouble);
  const at::Tensor v = torch::randn({1, 1, kNumKeypoints, 3}, torch::kDouble);
  Evaluation parabola;
  parabola.decoded.fk.positions = 0.01 * (a * t * t + v * t);
  EXPECT_NEAR(smoothness()->loss(parabola).item<double>(), 0, 1e-12);

  // A 1 mm alternating offset on one joint: a third difference of 8 mm on every frame triple.
  Evaluation jittered = parabola;
  jittered.decoded.fk.positions = parabola.decoded.fk.positions.clone();
  const at::Tensor sign = 1 - 2 * torch::arange(frames, torch::kDouble).remainder(2);
  jittered.decoded.fk.positions.select(-2, kLeftKnee).select(-1, 0) += 1e-3 * sign.view({1, -1});
  EXPECT_NEAR(smoothness()->loss(jittered).item<double>(), 64e-6 / kNumJoints, 1e-12);

  // The fingertips (keypoints past the joints) are not scored, and short windows score zero.
  Evaluation tips = parabola;
  tips.decoded.fk.positions = parabola.decoded.fk.positions.clone();
  tips.decoded.fk.positions.select(-2, kNumJoints).select(-1, 0) += 1e-3 * sign.view({1, -1});
  EXPECT_NEAR(smoothness()->loss(tips).item<double>(), 0, 1e-12);
  Evaluation short_window;
  short_window.decoded.fk.positions = parabola.decoded.fk.positions.slice(1, 0, 3);
  EXPECT_EQ(smoothness()->loss(short_window).item<double>(), 0);
}

TEST(OptimizerTest, ReducesTheCloseLossOnATinyModel) {
  // Random weights: an untrained x0 predictor ignores its input, so nothing would move.
  torch::manual_seed(6);
  const diffusion::Prior prior = testing::standing_prior(0.1, 0.3);
  const TorchBody tb(model());
  const int frames = 16;
  const at::Tensor z0 = torch::randn({1, frames, motion::kFeatureDim});
  // Targets: the head and the right wrist 10 cm off where the unoptimised motion has them.
  at::Tensor start;
  {
    torch::NoGradGuard no_grad;
    start = evaluate(prior, tb, z0, 2, false).decoded.fk.positions;
  }
  const std::vector<Point> points = {{Point::kKeypoint, kHead}, {Point::kKeypoint, kRightWrist}};
  const at::Tensor targets =
      torch::stack({start.select(2, kHead), start.select(2, kRightWrist)}, 2) + 0.1;
  const Task task = {close(points, targets, torch::ones({1, frames, 2}))};
  Schedule s{"test", {Stage{40, 2, 5e-2, 5, 10, {{"close", 1}}}}, 0};
  const DnoResult r = optimize(prior, tb, task, z0, s);
  ASSERT_EQ(r.steps, 40);
  EXPECT_LT(r.losses.back(), 0.5 * r.losses.front())
      << r.losses.front() << " -> " << r.losses.back();
}

TEST(OptimizerTest, CarriedMomentsContinueAdamAcrossCalls) {
  torch::manual_seed(6);
  const diffusion::Prior prior = testing::standing_prior(0.1, 0.3);
  const TorchBody tb(model());
  const int frames = 16;
  const at::Tensor z0 = torch::randn({1, frames, motion::kFeatureDim});
  at::Tensor start;
  {
    torch::NoGradGuard no_grad;
    start = evaluate(prior, tb, z0, 1, false).decoded.fk.positions;
  }
  const std::vector<Point> points = {{Point::kKeypoint, kHead}};
  const Task task = {
      close(points, start.select(2, kHead).unsqueeze(2) + 0.1, torch::ones({1, frames, 1}))};
  const auto run = [&](const at::Tensor& from, int steps, AdamMoments* moments) {
    return optimize(prior, tb, task, from,
                    {"test", {Stage{steps, 1, 1e-2, 0, 0, {{"close", 1}}}}, 0}, nullptr, moments);
  };
  // Four updates in one call, and two and two with the moments carried, end on the same noise
  // (each call keeps its best evaluation: here, its last, as every update brings the head nearer).
  AdamMoments whole;
  const DnoResult once = run(z0, 4, &whole);
  for (size_t i = 1; i < once.losses.size(); ++i) ASSERT_LT(once.losses[i], once.losses[i - 1]);
  EXPECT_TRUE(torch::equal(whole.steps, torch::full({1, frames, 1}, 4.0f)));
  AdamMoments carried;
  const DnoResult first = run(z0, 2, &carried);
  const DnoResult second = run(first.z, 2, &carried);
  EXPECT_TRUE(torch::allclose(second.z, once.z, 1e-5, 1e-6));
  EXPECT_TRUE(torch::equal(carried.steps, whole.steps));
  EXPECT_TRUE(torch::allclose(carried.m, whole.m, 1e-5, 1e-9));
  EXPECT_TRUE(torch::allclose(carried.v, whole.v, 1e-5, 1e-12));
  // The update is torch::optim::Adam's: the same four steps on the unit gradient through it.
  const auto torch_adam = [&](const torch::optim::AdamOptions& options) {
    at::Tensor z = z0.clone().requires_grad_(true);
    torch::optim::Adam adam({z}, options);
    for (int step = 0; step < 4; ++step) {
      adam.zero_grad();
      task[0]->loss(evaluate(prior, tb, z, 1, false)).backward();
      {
        torch::NoGradGuard guard;
        z.grad().div_(z.grad().norm());
      }
      adam.step();
    }
    return z.detach();
  };
  EXPECT_TRUE(torch::allclose(torch_adam(torch::optim::AdamOptions(1e-2)), once.z, 1e-5, 1e-6));
  // A stage's own decay rates are torch's betas.
  {
    Stage st{4, 1, 1e-2, 0, 0, {{"close", 1}}};
    st.beta1 = 0.5;
    st.beta2 = 0.9;
    const DnoResult own = optimize(prior, tb, task, z0, {"test", {st}, 0});
    // It keeps its best evaluation: its last, as every update brings the head nearer.
    for (size_t i = 1; i < own.losses.size(); ++i) ASSERT_LT(own.losses[i], own.losses[i - 1]);
    EXPECT_TRUE(torch::allclose(torch_adam(torch::optim::AdamOptions(1e-2).betas({0.5, 0.9})),
                                own.z, 1e-5, 1e-6));
    EXPECT_FALSE(torch::allclose(own.z, once.z, 1e-5, 1e-6));
  }
  // Without them the second call starts Adam afresh, and its first update moves every coordinate
  // by about the learning rate, whatever its gradient.
  const DnoResult fresh = run(first.z, 1, nullptr);
  const at::Tensor moved = (fresh.z - first.z).abs();
  EXPECT_GT(moved.min().item<float>(), 0.9e-2f);
  EXPECT_FALSE(torch::allclose(second.z, run(first.z, 2, nullptr).z, 1e-5, 1e-6));
}

TEST(OptimizerTest, SchedulesAreData) {
  const auto paper = schedule("paper");
  ASSERT_TRUE(paper.ok());
  ASSERT_EQ(paper->stages.size(), 2u);
  EXPECT_EQ(paper->stages[0].steps, 800);
  EXPECT_EQ(paper->stages[0].ddim_steps, 10);
  EXPECT_DOUBLE_EQ(paper->stages[0].weights.at("likelihood"), 0.5);
  EXPECT_DOUBLE_EQ(paper->stages[1].weights.at("foot"), 0.1);
  const auto fast = schedule("fast");
  ASSERT_TRUE(fast.ok());
  int64_t paper_passes = 0, fast_passes = 0;
  for (const auto& st : paper->stages) paper_passes += st.steps * st.ddim_steps;
  for (const auto& st : fast->stages) fast_passes += st.steps * st.ddim_steps;
  EXPECT_LE(fast_passes * 50, paper_passes);
  // fast weighs the feet's slide at 100 in both stages, the paper at its own 0.5 then 0.1.
  for (const auto& st : fast->stages) EXPECT_DOUBLE_EQ(st.weights.at("foot"), 100);
  // Only fast's second stage smooths; the paper's schedule and the plans' do not.
  EXPECT_EQ(fast->stages[0].weights.count("smoothness"), 0u);
  EXPECT_DOUBLE_EQ(fast->stages[1].weights.at("smoothness"), 100);
  for (const auto& st : paper->stages) EXPECT_EQ(st.weights.count("smoothness"), 0u);
  const auto plans = schedule("plans");
  ASSERT_TRUE(plans.ok());
  EXPECT_DOUBLE_EQ(plans->stages[1].weights.at("foot"), fast->stages[1].weights.at("foot"));
  EXPECT_EQ(plans->stages[1].ddim_steps, fast->stages[1].ddim_steps);
  EXPECT_EQ(plans->stages[1].weights.count("smoothness"), 0u);
  EXPECT_NE(schedule("slow").status().message().find("not paper, fast, plans"), std::string::npos);
}

TEST(OptimizerTest, ScheduleFilesAreReadStrictly) {
  // A misspelt weight would turn its objective off without a word: every key and weight name
  // must be known.
  testing::ScopedTempDir dir;
  auto read = [&](const std::string& name, const std::string& text) {
    const std::string path = dir.file(name);
    std::ofstream(path) << text;
    return schedule(path);
  };
  const std::string stage =
      R"("steps": 2, "ddim_steps": 1, "learning_rate": 0.04, "weights": {"close": 1})";
  ASSERT_TRUE(read("ok.json", "{\"stages\": [{" + stage + "}]}").ok());
  const auto betas =
      read("betas.json", "{\"stages\": [{\"beta1\": 0.5, \"beta2\": 0.9, " + stage + "}]}");
  ASSERT_TRUE(betas.ok()) << betas.status().to_string();
  EXPECT_DOUBLE_EQ(betas->stages[0].beta1, 0.5);
  EXPECT_DOUBLE_EQ(betas->stages[0].beta2, 0.9);
  EXPECT_DOUBLE_EQ(read("ok.json", "{\"stages\": [{" + stage + "}]}")->stages[0].beta2, 0.999);
  for (const char* bad : {"\"beta2\": 1", "\"beta1\": -0.5"}) {
    const auto beta =
        read("beta.json", "{\"stages\": [{" + std::string(bad) + ", " + stage + "}]}");
    ASSERT_FALSE(beta.ok()) << bad;
    EXPECT_NE(beta.status().message().find("beta.json: stages[0]: beta1 and beta2 in [0, 1)"),
              std::string::npos)
        << beta.status().message();
  }
  // A stage may choose its own precision; one that does not follows the schedule.
  const auto mixed = read("mixed.json", "{\"bf16\": true, \"stages\": [{" + stage + "}, {" + stage +
                                            ", \"bf16\": false}]}");
  ASSERT_TRUE(mixed.ok()) << mixed.status().to_string();
  EXPECT_TRUE(mixed->stage_bf16(mixed->stages[0]));
  EXPECT_FALSE(mixed->stage_bf16(mixed->stages[1]));
  const auto top = read("top.json", "{\"stage\": [], \"stages\": [{" + stage + "}]}");
  ASSERT_FALSE(top.ok());
  EXPECT_NE(top.status().message().find("top.json: unknown key 'stage' (expected name, tolerance, "
                                        "bf16, stages)"),
            std::string::npos)
      << top.status().message();
  const auto key = read("key.json", "{\"stages\": [{\"lr\": 1, " + stage + "}]}");
  ASSERT_FALSE(key.ok());
  EXPECT_NE(key.status().message().find("unknown key 'stages[0].lr'"), std::string::npos)
      << key.status().message();
  const auto weight = read(
      "weight.json",
      R"({"stages": [{"steps": 2, "ddim_steps": 1, "learning_rate": 0.04, "weights": {"closee": 1}}]})");
  ASSERT_FALSE(weight.ok());
  EXPECT_NE(weight.status().message().find("stages[0].weights.closee: no objective of that name "
                                           "(close"),
            std::string::npos)
      << weight.status().message();
}

}  // namespace
}  // namespace fusion::dno

namespace fusion::dno {
namespace {

TEST(TasksTest, NamesAndErrors) {
  const auto vr = task_spec("vr");
  ASSERT_TRUE(vr.ok());
  EXPECT_EQ(vr->positions.size(), 13u);  // head, wrists, 10 fingertips
  EXPECT_EQ(vr->orientations.size(), 3u);
  EXPECT_EQ(task_spec("left_foot")->positions, std::vector<int>({body::kLeftFoot}));
  const auto bad = task_spec("left_knee");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("unknown task 'left_knee' (expected one of pelvis"),
            std::string::npos);
}

}  // namespace
}  // namespace fusion::dno

#include "dno/ik.h"

namespace fusion::dno {
namespace {

TEST(IkTest, ReachesObservedPointsOfAReachablePose) {
  const BodyModel& m = model();
  // Arms and fingers moved, legs at rest, the root where IK puts it (under the head, at the rest
  // pelvis height): every observed point is reachable.
  Pose truth = Pose::rest();
  truth.axis_angle[kLeftShoulder] = Eigen::Vector3f(0.2f, 0.4f, -0.6f);
  truth.axis_angle[kRightElbow] = Eigen::Vector3f(0, 1.0f, 0);
  truth.axis_angle[kRightIndex2] = Eigen::Vector3f(0, 0, 0.8f);
  FkFrame fk;
  forward_kinematics(m, truth, &fk);
  truth.translation =
      Eigen::Vector3f(fk.positions[kHead].x(), m.pelvis_height_m(), fk.positions[kHead].z()) -
      m.rest_positions()[kPelvis];
  forward_kinematics(m, truth, &fk);
  const auto spec = *task_spec("vr");
  IkFrameTargets t;
  for (int k : spec.positions) t.positions.push_back(fk.positions[k]);
  for (int k : spec.orientations) t.rotations.push_back(fk.rotations[k]);
  const auto poses = solve_ik(m, {spec.positions, spec.orientations}, {t, t});
  ASSERT_EQ(poses.size(), 2u);
  FkFrame solved;
  forward_kinematics(m, poses[1], &solved);
  for (size_t i = 0; i < spec.positions.size(); ++i)
    EXPECT_LT((solved.positions[spec.positions[i]] - t.positions[i]).norm(), 5e-3f)
        << keypoint_names()[spec.positions[i]];
  EXPECT_EQ(poses[1].axis_angle[kLeftKnee], Eigen::Vector3f::Zero());  // legs stay at rest
}

}  // namespace
}  // namespace fusion::dno
