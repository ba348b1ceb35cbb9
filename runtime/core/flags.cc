#include "core/flags.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "core/strings.h"

namespace fusion {

Result<Flags> Flags::parse(int argc, char** argv, std::span<const Flag> flags, int first,
                           bool positional) {
  const auto find = [&](const std::string& name) -> const Flag* {
    for (const Flag& f : flags)
      if (name == f.name) return &f;
    return nullptr;
  };
  Flags out;
  for (int i = first; i < argc; ++i) {
    const std::string arg = argv[i];
    if (!arg.starts_with("--")) {
      if (!positional)
        return Status::error(ErrorCode::kInvalidArgument, cat("unexpected argument '", arg, "'"));
      out.positional_.push_back(arg);
      continue;
    }
    const Flag* f = find(arg);
    if (f == nullptr) {
      std::vector<std::string> names;
      for (const Flag& g : flags) names.emplace_back(g.name);
      return Status::error(ErrorCode::kInvalidArgument,
                           cat("unknown argument '", arg, "' (", closest_names(arg, names), "?)"));
    }
    std::vector<std::string>& values = out.values_[arg];
    if (f->value == nullptr) {
      out.order_.emplace_back(arg, "");
      continue;
    }
    const int before = i;
    while (i + 1 < argc && !std::string_view(argv[i + 1]).starts_with("--")) {
      values.emplace_back(argv[++i]);
      out.order_.emplace_back(arg, values.back());
      if (!f->many) break;
    }
    if (i == before) return Status::error(ErrorCode::kInvalidArgument, cat(arg, " needs a value"));
  }
  for (const Flag& f : flags)
    if (f.required && !out.has(f.name))
      return Status::error(ErrorCode::kInvalidArgument, cat(f.name, " is required"));
  return out;
}

std::string Flags::get(const std::string& name, const std::string& fallback) const {
  const auto it = values_.find(name);
  return it == values_.end() || it->second.empty() ? fallback : it->second.back();
}

std::vector<std::string> Flags::all(const std::string& name) const {
  const auto it = values_.find(name);
  return it == values_.end() ? std::vector<std::string>{} : it->second;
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
  if (text.empty() || *end != '\0' || !(v > 0) || !std::isfinite(v))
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

std::string usage(const char* tool, std::span<const char* const> synopsis,
                  std::span<const Flag> flags) {
  std::string out;
  for (size_t i = 0; i < synopsis.size(); ++i)
    out += cat(i == 0 ? "usage: " : "       ", tool, " ", synopsis[i], "\n");
  if (synopsis.empty()) out += cat("usage: ", tool, " [flags]\n");
  size_t width = 0;
  const auto spelled = [](const Flag& f) {
    return cat(f.name, f.value ? " " : "", f.value ? f.value : "", f.many ? "..." : "");
  };
  for (const Flag& f : flags) width = std::max(width, spelled(f).size());
  for (const Flag& f : flags) {
    const std::string s = spelled(f);
    out += cat("  ", s, std::string(width + 2 - s.size(), ' '), f.help,
               f.required ? " (required)" : "", "\n");
  }
  return out;
}

int run_tool(const char* name, std::span<const char* const> synopsis, std::span<const Flag> flags,
             int argc, char** argv, const std::function<Status(const Flags&)>& body) {
  for (int i = 1; i < argc; ++i) {
    if (std::string_view(argv[i]) == "--help") {
      std::fputs(usage(name, synopsis, flags).c_str(), stdout);
      return 0;
    }
  }
  const auto parsed = Flags::parse(argc, argv, flags);
  if (!parsed.ok()) {
    std::fprintf(stderr, "%s: %s\n%s", name, parsed.status().message().c_str(),
                 usage(name, synopsis, flags).c_str());
    return 2;
  }
  const Status s = body(*parsed);
  if (!s.ok()) {
    std::fprintf(stderr, "%s: %s\n", name, s.message().c_str());
    return 1;
  }
  return 0;
}

}  // namespace fusion
