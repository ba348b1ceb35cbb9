#include "dno/contact_plan.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "support/temp_dir.h"

namespace fusion::dno {
namespace {

const body::BodyModel& body() { return *body::BodyModel::default_body(); }

void expect_error(const std::string& json, const std::string& fragment) {
  Result<ContactPlan> p = parse_contact_plan(json, body(), "plan.json");
  ASSERT_FALSE(p.ok()) << json;
  EXPECT_NE(p.status().message().find(fragment), std::string::npos) << p.status().message();
  EXPECT_EQ(p.status().message().rfind("plan.json", 0), 0u) << p.status().message();
}

TEST(ContactPlan, ParsesAndTurnsIntoPairsPerFrame) {
  const std::string json = R"({"name": "clap", "instruction": "clap", "duration_s": 4,
      "contacts": [{"a": "left_palm", "b": "right_palm", "start_s": 1.0, "end_s": 1.2}]})";
  Result<ContactPlan> p = parse_contact_plan(json, body(), "plan.json");
  ASSERT_TRUE(p.ok()) << p.status().message();
  const auto pairs = contact_pairs(p.value(), body(), 30, 120);
  ASSERT_EQ(pairs.size(), 7u);  // frames 30..36
  EXPECT_EQ(pairs.front().frame, 30);
  EXPECT_EQ(pairs.front().a, body().find_site("left_palm"));
  // Round trip through its JSON.
  Result<ContactPlan> again = parse_contact_plan(contact_plan_json(p.value()), body(), "x");
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again.value().contacts.size(), 1u);
  EXPECT_EQ(contact_task(p.value(), body(), 30, 120).size(), 6u);
}

TEST(ContactPlan, MalformedPlansSayWhatIsWrong) {
  expect_error("{not json", "not JSON");
  expect_error("[1, 2]", "a JSON object");
  expect_error(R"({"contacts": []})", "no contacts");
  expect_error(R"({"duration_s": 4})", "'contacts'");
  expect_error(R"({"contacts": [{"a": "left_palm", "b": "right_plam", "start_s": 1, "end_s": 2}]})",
               "contacts[0]: unknown site 'right_plam' (did you mean right_palm");
  expect_error(R"({"contacts": [{"a": "left_palm", "b": "right_palm", "start_s": 3, "end_s": 5}]})",
               "within the plan's 0-4 s");
  expect_error(R"({"contacts": [{"a": "left_palm", "b": "right_palm", "start_s": 2, "end_s": 1}]})",
               "not an interval");
  expect_error(R"({"contacts": [{"a": "nose", "b": "nose", "start_s": 1, "end_s": 2}]})",
               "cannot touch itself");
  expect_error(R"({"contacts": [{"a": "nose", "b": "chin", "end_s": 2}]})", "'start_s'");
}

TEST(ContactPlan, TheShippedLibraryIsValidAndLargeEnough) {
  Result<std::vector<ContactPlan>> plans =
      load_contact_plans(FUSION_SOURCE_DIR "/models/contact_plans", body());
  ASSERT_TRUE(plans.ok()) << plans.status().message();
  EXPECT_GE(plans.value().size(), 20u);
  for (const ContactPlan& p : plans.value()) {
    EXPECT_FALSE(p.instruction.empty()) << p.name;
    EXPECT_FALSE(contact_pairs(p, body(), 30, 120).empty()) << p.name;
  }
}

TEST(ContactPlan, AFileNamesItselfInErrors) {
  testing::ScopedTempDir dir;
  const std::string path = (dir.path() / "bad.json").string();
  std::ofstream(path) << R"({"contacts": [{"a": "left_palm"}]})";
  Result<ContactPlan> p = load_contact_plan(path, body());
  ASSERT_FALSE(p.ok());
  EXPECT_NE(p.status().message().find("bad.json': contacts[0]: 'b'"), std::string::npos)
      << p.status().message();
}

}  // namespace
}  // namespace fusion::dno
