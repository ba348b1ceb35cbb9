// Command-line flags of the form --name value, shared by fusion-train, fusion-sample and
// fusion-eval, and the main() they all have: argument errors exit 2 with the usage, failures
// exit 1 with the message, both prefixed with the tool's name.
#pragma once

#include <functional>
#include <map>
#include <string>
#include <vector>

#include "core/status.h"

namespace fusion::tools {

class Flags {
 public:
  // Every flag must be in `known` and take a value; every one in `required` must be given.
  static Result<Flags> parse(int argc, char** argv, const std::vector<std::string>& known,
                             const std::vector<std::string>& required);

  bool has(const std::string& name) const { return values_.count(name) > 0; }
  std::string get(const std::string& name, const std::string& fallback = "") const;
  // The flag's value as an integer >= 1, or `fallback` when it is absent.
  Result<int> positive(const std::string& name, int fallback) const;
  // The flag's value as a number > 0, or `fallback` when it is absent.
  Result<double> positive_number(const std::string& name, double fallback) const;
  // The flag's value as a finite number >= 0, or `fallback` when it is absent.
  Result<double> number(const std::string& name, double fallback) const;

 private:
  std::map<std::string, std::string> values_;
};

int run_tool(const char* name, const char* usage, int argc, char** argv,
             const std::vector<std::string>& known, const std::vector<std::string>& required,
             const std::function<Status(const Flags&)>& body);

}  // namespace fusion::tools
