// Small string helpers used to build messages.
#pragma once

#include <algorithm>
#include <sstream>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace fusion {

// Concatenates anything that streams: cat("array '", name, "' has ", n, " dims").
template <typename... Args>
std::string cat(const Args&... args) {
  std::ostringstream out;
  (out << ... << args);
  return out.str();
}

// A TCP port written in full ("8080"): the number, or -1 for anything else ("80x", "", 70000);
// 0 ("any free port") is a port.
inline int parse_port(std::string_view text) {
  if (text.empty() || text.size() > 5) return -1;
  int port = 0;
  for (const char c : text) {
    if (c < '0' || c > '9') return -1;
    port = 10 * port + (c - '0');
  }
  return port <= 65535 ? port : -1;
}

// Levenshtein distance: insertions, deletions and substitutions.
inline size_t edit_distance(std::string_view x, std::string_view y) {
  std::vector<size_t> row(y.size() + 1);
  for (size_t j = 0; j <= y.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= x.size(); ++i) {
    size_t diagonal = row[0];
    row[0] = i;
    for (size_t j = 1; j <= y.size(); ++j) {
      const size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (x[i - 1] == y[j - 1] ? 0 : 1)});
      diagonal = up;
    }
  }
  return row[y.size()];
}

// The `count` names closest to `name`, comma-separated, for "did you mean" messages.
template <typename Names>
std::string closest_names(std::string_view name, const Names& names, size_t count = 3) {
  std::vector<std::pair<size_t, std::string>> ranked;
  for (const auto& n : names) ranked.emplace_back(edit_distance(name, n), std::string(n));
  std::sort(ranked.begin(), ranked.end());
  std::string out;
  for (size_t i = 0; i < count && i < ranked.size(); ++i)
    out += cat(i ? ", " : "", ranked[i].second);
  return out;
}

}  // namespace fusion
