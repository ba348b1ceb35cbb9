#include "dno/contact_plan.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/strings.h"

namespace fusion::dno {
namespace {

using nlohmann::json;

Status bad(std::string_view source, std::string_view what) {
  return Status::error(ErrorCode::kInvalidArgument, cat(source, ": ", what));
}

// The three closest site names, for a helpful error.
std::string suggestions(std::string_view name, const body::BodyModel& body) {
  std::vector<std::string> names;
  for (const auto& s : body.contact_sites()) names.push_back(s.name);
  return cat(" (did you mean ", closest_names(name, names),
             "? fusion-make --list-sites lists them all)");
}

}  // namespace

Result<ContactPlan> parse_contact_plan(std::string_view text, const body::BodyModel& body,
                                       std::string_view source) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::parse_error& e) {
    return Status::error(ErrorCode::kParseError, cat(source, ": not JSON: ", e.what()));
  }
  if (!j.is_object()) return bad(source, "a plan is a JSON object");
  ContactPlan plan;
  try {
    plan.name = j.value("name", std::string());
    plan.instruction = j.value("instruction", std::string());
    plan.duration_s = j.value("duration_s", 4.0);
  } catch (const json::exception&) {
    return bad(source, "'name' and 'instruction' are strings, 'duration_s' a number");
  }
  if (!(plan.duration_s > 0) || plan.duration_s > 60)
    return bad(source, cat("duration_s ", plan.duration_s, " is not in (0, 60] s"));
  if (!j.contains("contacts") || !j["contacts"].is_array())
    return bad(source, "'contacts' (an array) is missing");
  for (size_t i = 0; i < j["contacts"].size(); ++i) {
    const json& c = j["contacts"][i];
    const std::string where = cat(source, ": contacts[", i, "]");
    if (!c.is_object()) return bad(where, "is not an object");
    PlannedContact pc;
    for (const char* key : {"a", "b"}) {
      if (!c.contains(key) || !c[key].is_string())
        return bad(where, cat("'", key, "' (a site name) is missing"));
      const std::string name = c[key].get<std::string>();
      if (body.find_site(name) < 0)
        return bad(where, cat("unknown site '", name, "'", suggestions(name, body)));
      (std::string_view(key) == "a" ? pc.a : pc.b) = name;
    }
    if (pc.a == pc.b) return bad(where, cat("a site cannot touch itself ('", pc.a, "')"));
    for (const char* key : {"start_s", "end_s"}) {
      if (!c.contains(key) || !c[key].is_number())
        return bad(where, cat("'", key, "' (seconds) is missing"));
    }
    pc.start_s = c["start_s"].get<double>();
    pc.end_s = c["end_s"].get<double>();
    if (!std::isfinite(pc.start_s) || !std::isfinite(pc.end_s) || pc.start_s < 0 ||
        pc.end_s > plan.duration_s || pc.end_s < pc.start_s)
      return bad(where, cat("times ", pc.start_s, "-", pc.end_s, " s are not an interval within ",
                            "the plan's 0-", plan.duration_s, " s"));
    plan.contacts.push_back(std::move(pc));
  }
  if (plan.contacts.empty()) return bad(source, "the plan has no contacts");
  return plan;
}

Result<ContactPlan> load_contact_plan(const std::string& path, const body::BodyModel& body) {
  std::ifstream in(path);
  if (!in) return Status::error(ErrorCode::kNotFound, cat("'", path, "': cannot open"));
  std::stringstream s;
  s << in.rdbuf();
  FUSION_ASSIGN_OR_RETURN(ContactPlan plan, parse_contact_plan(s.str(), body, cat("'", path, "'")));
  if (plan.name.empty()) plan.name = std::filesystem::path(path).stem().string();
  return plan;
}

Result<std::vector<ContactPlan>> load_contact_plans(const std::string& dir,
                                                    const body::BodyModel& body) {
  std::error_code ec;
  std::vector<std::string> paths;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec))
    if (e.path().extension() == ".json") paths.push_back(e.path().string());
  if (ec) return Status::error(ErrorCode::kNotFound, cat("'", dir, "': ", ec.message()));
  std::sort(paths.begin(), paths.end());
  std::vector<ContactPlan> plans;
  for (const std::string& p : paths) {
    FUSION_ASSIGN_OR_RETURN(ContactPlan plan, load_contact_plan(p, body));
    plans.push_back(std::move(plan));
  }
  return plans;
}

std::string contact_plan_json(const ContactPlan& plan) {
  json j = {{"name", plan.name},
            {"instruction", plan.instruction},
            {"duration_s", plan.duration_s},
            {"contacts", json::array()}};
  for (const PlannedContact& c : plan.contacts)
    j["contacts"].push_back({{"a", c.a}, {"b", c.b}, {"start_s", c.start_s}, {"end_s", c.end_s}});
  return j.dump(2);
}

std::vector<ContactPair> contact_pairs(const ContactPlan& plan, const body::BodyModel& body,
                                       double fps, int frames) {
  std::vector<ContactPair> out;
  for (const PlannedContact& c : plan.contacts) {
    const int a = body.find_site(c.a), b = body.find_site(c.b);
    const int first = std::max(0, static_cast<int>(std::lround(c.start_s * fps)));
    const int last = std::min(frames - 1, static_cast<int>(std::lround(c.end_s * fps)));
    for (int f = first; f <= last; ++f) out.push_back({a, b, f});
  }
  return out;
}

Task contact_task(const ContactPlan& plan, const body::BodyModel& body, double fps, int frames) {
  return {likelihood(),
          decorrelation(),
          foot_skating(),
          foot_height(),
          contact(contact_pairs(plan, body, fps, frames)),
          penetration(body)};
}

}  // namespace fusion::dno
