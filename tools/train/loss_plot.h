// The training record as a picture: losses against steps (log scale), SVG.
#pragma once

#include <string>
#include <vector>

namespace fusion::tools {

struct LossSeries {
  std::string name;
  std::string colour;
  std::vector<std::pair<double, double>> points;  // (step, loss)
};

std::string loss_plot_svg(const std::vector<LossSeries>& series, const std::string& title);

}  // namespace fusion::tools
