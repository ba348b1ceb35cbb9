// Self-contact plans (paper, section 4): which two labelled contact sites touch, and when, as
// data. A plan is the JSON an animator writes or a language model returns:
//
//   {"name": "clap_twice", "instruction": "clap your hands twice", "duration_s": 4,
//    "contacts": [{"a": "left_palm", "b": "right_palm", "start_s": 1.0, "end_s": 1.2}, ...]}
//
// Parsing validates everything against the body's sites and the window, and a bad plan fails
// naming the file (or source), the contact's index and the field. contact_task() turns a plan
// into DNO objectives: L_contact on every frame of every interval, plus the prior terms and
// self-penetration.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "body/body_model.h"
#include "core/status.h"
#include "dno/objectives.h"

namespace fusion::dno {

struct PlannedContact {
  std::string a, b;  // contact site names
  double start_s = 0, end_s = 0;
};

struct ContactPlan {
  std::string name;
  std::string instruction;
  double duration_s = 4;
  std::vector<PlannedContact> contacts;
};

// `source` names the text in errors (a path, "language model answer", ...).
Result<ContactPlan> parse_contact_plan(std::string_view json, const body::BodyModel& body,
                                       std::string_view source);
Result<ContactPlan> load_contact_plan(const std::string& path, const body::BodyModel& body);
// Every *.json in a folder, sorted by name.
Result<std::vector<ContactPlan>> load_contact_plans(const std::string& dir,
                                                    const body::BodyModel& body);

std::string contact_plan_json(const ContactPlan& plan);

// (site a, site b, frame) for every frame of every planned interval, frames at `fps` clipped to
// [0, frames).
std::vector<ContactPair> contact_pairs(const ContactPlan& plan, const body::BodyModel& body,
                                       double fps, int frames);

// The prior terms, L_contact over the plan and capsule self-penetration.
Task contact_task(const ContactPlan& plan, const body::BodyModel& body, double fps, int frames);

}  // namespace fusion::dno
