#include "flags.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "core/strings.h"

namespace fusion::tools {

Result<Flags> Flags::parse(int argc, char** argv, const std::vector<std::string>& known,
                           const std::vector<std::string>& required) {
  Flags flags;
  for (int i = 1; i < argc; ++i) {
    const std::string name = argv[i];
    if (std::find(known.begin(), known.end(), name) == known.end())
      return Status::error(ErrorCode::kInvalidArgument, cat("unknown argument '", name, "'"));
    if (i + 1 >= argc)
      return Status::error(ErrorCode::kInvalidArgument, cat(name, " needs a value"));
    flags.values_[name] = argv[++i];
  }
  for (const std::string& name : required)
    if (!flags.has(name))
      return Status::error(ErrorCode::kInvalidArgument, cat(name, " is required"));
  return flags;
}

std::string Flags::get(const std::string& name, const std::string& fallback) const {
  const auto it = values_.find(name);
  return it == values_.end() ? fallback : it->second;
}

Result<int> Flags::positive(const std::string& name, int fallback) const {
  if (!has(name)) return fallback;
  const std::string text = get(name);
  char* end = nullptr;
  const long v = std::strtol(text.c_str(), &end, 10);
  if (text.empty() || *end != '\0' || v < 1 || v > 1'000'000'000)
    return Status::error(ErrorCode::kInvalidArgument,
                         cat(name, ": '", text, "' is not a positive integer"));
  return static_cast<int>(v);
}

Result<double> Flags::positive_number(const std::string& name, double fallback) const {
  if (!has(name)) return fallback;
  const std::string text = get(name);
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0' || !(v > 0))
    return Status::error(ErrorCode::kInvalidArgument,
                         cat(name, ": '", text, "' is not a positive number"));
  return v;
}

Result<double> Flags::number(const std::string& name, double fallback) const {
  if (!has(name)) return fallback;
  const std::string text = get(name);
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0' || !std::isfinite(v) || v < 0)
    return Status::error(ErrorCode::kInvalidArgument,
                         cat(name, ": '", text, "' is not a number >= 0"));
  return v;
}

int run_tool(const char* name, const char* usage, int argc, char** argv,
             const std::vector<std::string>& known, const std::vector<std::string>& required,
             const std::function<Status(const Flags&)>& body) {
  const auto flags = Flags::parse(argc, argv, known, required);
  if (!flags.ok()) {
    std::fprintf(stderr, "%s: %s\n%s", name, flags.status().message().c_str(), usage);
    return 2;
  }
  const Status s = body(*flags);
  if (!s.ok()) {
    std::fprintf(stderr, "%s: %s\n", name, s.message().c_str());
    return 1;
  }
  return 0;
}

}  // namespace fusion::tools
