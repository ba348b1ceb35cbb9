// Small string helpers used to build messages.
#pragma once

#include <sstream>
#include <string>

namespace fusion {

// Concatenates anything that streams: cat("array '", name, "' has ", n, " dims").
template <typename... Args>
std::string cat(const Args&... args) {
  std::ostringstream out;
  (out << ... << args);
  return out.str();
}

}  // namespace fusion
