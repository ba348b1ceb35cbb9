// The contact planner (paper, section 4): an instruction ("clap twice") to a self-contact plan,
// written by a language model behind an OpenAI-compatible chat endpoint (POST
// {url}/chat/completions). The prompt gives the contact sites and worked examples (plans from
// the shipped library); every answer is validated as a plan (dno::parse_contact_plan), and a
// malformed one is sent back with what was wrong, up to `attempts` times.
//
// The endpoint and key are the user's: from the config or the environment (FUSION_LLM_URL,
// FUSION_LLM_MODEL, FUSION_LLM_API_KEY). The key is sent as a bearer token and never logged.
// Thread-compatible: one plan() at a time per Planner.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "body/body_model.h"
#include "core/status.h"
#include "dno/contact_plan.h"

namespace fusion::planner {

struct PlannerConfig {
  std::string url;  // e.g. "http://127.0.0.1:8000/v1"
  std::string model = "gpt-4o-mini";
  std::string api_key;  // never logged
  double timeout_s = 30;
  int attempts = 3;
  double duration_s = 4;  // the window the plan must fit
};

// The environment's FUSION_LLM_URL, FUSION_LLM_MODEL, FUSION_LLM_API_KEY over the defaults.
PlannerConfig planner_config_from_env();

class Planner {
 public:
  Planner(PlannerConfig config, std::shared_ptr<const body::BodyModel> body,
          std::vector<dno::ContactPlan> examples);

  Result<dno::ContactPlan> plan(const std::string& instruction) const;
  std::string system_prompt() const;

 private:
  PlannerConfig config_;
  std::shared_ptr<const body::BodyModel> body_;
  std::vector<dno::ContactPlan> examples_;
};

}  // namespace fusion::planner
