#include "service/planner/planner.h"

#include <curl/curl.h>

#include <cstdlib>
#include <mutex>
#include <nlohmann/json.hpp>

#include "core/log.h"
#include "core/strings.h"

namespace fusion::planner {
namespace {

using nlohmann::json;

size_t append(char* data, size_t size, size_t count, void* out) {
  static_cast<std::string*>(out)->append(data, size * count);
  return size * count;
}

// One chat completion: the assistant's text, or why there is none.
Result<std::string> complete(const PlannerConfig& c, const json& messages) {
  static std::once_flag init;
  std::call_once(init, [] { curl_global_init(CURL_GLOBAL_DEFAULT); });
  const std::string url = c.url + (c.url.ends_with("/") ? "" : "/") + "chat/completions";
  const std::string body =
      json{{"model", c.model}, {"messages", messages}, {"temperature", 0}}.dump();
  CURL* curl = curl_easy_init();
  if (curl == nullptr) return Status::error(ErrorCode::kInternal, "curl_easy_init failed");
  curl_slist* headers = curl_slist_append(nullptr, "Content-Type: application/json");
  const std::string auth = "Authorization: Bearer " + c.api_key;
  if (!c.api_key.empty()) headers = curl_slist_append(headers, auth.c_str());
  std::string response;
  curl_easy_setopt(curl, CURLOPT_URL, url.c_str());
  curl_easy_setopt(curl, CURLOPT_HTTPHEADER, headers);
  curl_easy_setopt(curl, CURLOPT_POSTFIELDS, body.c_str());
  curl_easy_setopt(curl, CURLOPT_WRITEFUNCTION, append);
  curl_easy_setopt(curl, CURLOPT_WRITEDATA, &response);
  curl_easy_setopt(curl, CURLOPT_TIMEOUT_MS, static_cast<long>(c.timeout_s * 1000));
  curl_easy_setopt(curl, CURLOPT_NOSIGNAL, 1L);
  const CURLcode rc = curl_easy_perform(curl);
  long status = 0;
  curl_easy_getinfo(curl, CURLINFO_RESPONSE_CODE, &status);
  curl_slist_free_all(headers);
  curl_easy_cleanup(curl);
  const std::string where = cat("language model at ", c.url);
  if (rc == CURLE_OPERATION_TIMEDOUT)
    return Status::error(ErrorCode::kIoError, cat(where, ": no answer within ", c.timeout_s, " s"));
  if (rc != CURLE_OK)
    return Status::error(ErrorCode::kIoError, cat(where, ": ", curl_easy_strerror(rc)));
  if (status != 200)
    return Status::error(ErrorCode::kIoError,
                         cat(where, ": HTTP ", status, ": ", response.substr(0, 200)));
  const json j = json::parse(response, nullptr, false);
  if (j.is_discarded() || !j.contains("choices") || !j["choices"].is_array() ||
      j["choices"].empty() || !j["choices"][0].contains("message") ||
      !j["choices"][0]["message"].contains("content") ||
      !j["choices"][0]["message"]["content"].is_string())
    return Status::error(ErrorCode::kParseError,
                         cat(where, ": not a chat completion: ", response.substr(0, 200)));
  return j["choices"][0]["message"]["content"].get<std::string>();
}

// The JSON object in an answer (models like to wrap it in prose or ``` fences).
std::string json_of(const std::string& answer) {
  const auto first = answer.find('{'), last = answer.rfind('}');
  if (first == std::string::npos || last == std::string::npos || last < first) return answer;
  return answer.substr(first, last - first + 1);
}

}  // namespace

PlannerConfig planner_config_from_env() {
  PlannerConfig c;
  if (const char* v = std::getenv("FUSION_LLM_URL")) c.url = v;
  if (const char* v = std::getenv("FUSION_LLM_MODEL")) c.model = v;
  if (const char* v = std::getenv("FUSION_LLM_API_KEY")) c.api_key = v;
  return c;
}

Planner::Planner(PlannerConfig config, std::shared_ptr<const body::BodyModel> body,
                 std::vector<dno::ContactPlan> examples)
    : config_(std::move(config)), body_(std::move(body)), examples_(std::move(examples)) {}

std::string Planner::system_prompt() const {
  std::string sites;
  for (const auto& s : body_->contact_sites()) sites += (sites.empty() ? "" : ", ") + s.name;
  std::string prompt = cat(
      "You plan self-contact for a full-body motion generator. Given an instruction, answer with "
      "one JSON object and nothing else: {\"name\": snake_case, \"instruction\": the instruction, "
      "\"duration_s\": ",
      config_.duration_s,
      ", \"contacts\": [{\"a\": site, \"b\": site, \"start_s\": seconds, \"end_s\": seconds}]}. "
      "Two sites touch from start_s to end_s; times lie within 0 and duration_s; leave the first "
      "second to reach the first contact. Use only these sites: ",
      sites, ".\n\nExamples:\n");
  for (size_t i = 0; i < examples_.size() && i < 4; ++i)
    prompt += cat("Instruction: ", examples_[i].instruction, "\n",
                  dno::contact_plan_json(examples_[i]), "\n");
  return prompt;
}

Result<dno::ContactPlan> Planner::plan(const std::string& instruction) const {
  if (config_.url.empty())
    return Status::error(ErrorCode::kFailedPrecondition,
                         "no language model: set FUSION_LLM_URL (and FUSION_LLM_API_KEY) or the "
                         "planner's url in the config");
  json messages = json::array({{{"role", "system"}, {"content", system_prompt()}},
                               {{"role", "user"}, {"content", instruction}}});
  Status last;
  for (int attempt = 1; attempt <= std::max(1, config_.attempts); ++attempt) {
    FUSION_ASSIGN_OR_RETURN(const std::string answer, complete(config_, messages));
    Result<dno::ContactPlan> plan =
        dno::parse_contact_plan(json_of(answer), *body_, "the language model's plan");
    if (plan.ok()) {
      if (plan.value().instruction.empty()) plan.value().instruction = instruction;
      log::info("planner", "'", instruction, "': ", plan.value().contacts.size(),
                " contacts (attempt ", attempt, ")");
      return plan;
    }
    last = plan.status();
    log::warning("planner", "attempt ", attempt, ": ", last.message());
    messages.push_back({{"role", "assistant"}, {"content", answer}});
    messages.push_back({{"role", "user"},
                        {"content", cat("That is not a valid plan: ", last.message(),
                                        ". Answer again with only the corrected JSON object.")}});
  }
  return Status::error(ErrorCode::kInvalidArgument, cat("no valid plan after ", config_.attempts,
                                                        " answers; the last: ", last.message()));
}

}  // namespace fusion::planner
