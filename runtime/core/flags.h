// Command-line flags, one parser for every program: each declares its flags once (name, value,
// one line of help), and the usage text, --help and the errors come from that list, so no flag
// can be accepted and left out of the usage. Flags are "--name value", "--name" alone for a
// switch, or "--name v1 v2 ..." for a flag that takes several values; other arguments are
// positional. Argument errors exit 2 with the usage, failures exit 1, both prefixed with the
// program's name (run_tool).
#pragma once

#include <functional>
#include <map>
#include <span>
#include <string>
#include <vector>

#include "core/status.h"

namespace fusion {

struct Flag {
  const char* name;   // "--rate"
  const char* value;  // what it takes ("HZ"); nullptr: a switch, no value
  const char* help;   // one line
  bool required = false;
  bool many = false;  // takes every argument up to the next flag
};

class Flags {
 public:
  // argv[first..] against `flags`; positional arguments only when `positional` allows them.
  static Result<Flags> parse(int argc, char** argv, std::span<const Flag> flags, int first = 1,
                             bool positional = false);

  bool has(const std::string& name) const { return values_.count(name) > 0; }
  // The flag's value (the last one given), or `fallback` when it is absent.
  std::string get(const std::string& name, const std::string& fallback = "") const;
  // Every value of a `many` flag (empty when absent).
  std::vector<std::string> all(const std::string& name) const;
  const std::vector<std::string>& positional() const { return positional_; }
  // The flag's value as an integer >= 1, or `fallback` when it is absent.
  Result<int> positive(const std::string& name, int fallback) const;
  // The flag's value as a number > 0, or `fallback` when it is absent.
  Result<double> positive_number(const std::string& name, double fallback) const;
  // The flag's value as a finite number >= 0, or `fallback` when it is absent.
  Result<double> number(const std::string& name, double fallback) const;
  // Every flag given, in order, as (name, value): for a program that applies them onto a config.
  const std::vector<std::pair<std::string, std::string>>& in_order() const { return order_; }

 private:
  std::map<std::string, std::vector<std::string>> values_;
  std::vector<std::pair<std::string, std::string>> order_;
  std::vector<std::string> positional_;
};

// "usage: TOOL SYNOPSIS" (each synopsis line) and then one line per flag.
std::string usage(const char* tool, std::span<const char* const> synopsis,
                  std::span<const Flag> flags);

// The main() of a tool: parses, answers --help, runs `body`; exit codes as above.
int run_tool(const char* name, std::span<const char* const> synopsis, std::span<const Flag> flags,
             int argc, char** argv, const std::function<Status(const Flags&)>& body);

}  // namespace fusion
