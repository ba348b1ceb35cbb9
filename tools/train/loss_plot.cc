#include "loss_plot.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>

namespace fusion::tools {

std::string loss_plot_svg(const std::vector<LossSeries>& series, const std::string& title) {
  constexpr double kWidth = 720, kHeight = 400, kLeft = 70, kRight = 160, kTop = 40, kBottom = 50;
  double max_step = 1, lo = 1e30, hi = -1e30;
  for (const auto& s : series) {
    for (const auto& [step, loss] : s.points) {
      if (!(loss > 0) || !std::isfinite(loss)) continue;
      max_step = std::max(max_step, step);
      lo = std::min(lo, std::log10(loss));
      hi = std::max(hi, std::log10(loss));
    }
  }
  if (lo > hi) lo = -1, hi = 0;
  lo = std::floor(lo);
  hi = std::ceil(hi);
  if (hi <= lo) hi = lo + 1;
  const double pw = kWidth - kLeft - kRight, ph = kHeight - kTop - kBottom;
  auto x = [&](double step) { return kLeft + step / max_step * pw; };
  auto y = [&](double loss) { return kTop + (hi - std::log10(loss)) / (hi - lo) * ph; };
  std::ostringstream svg;
  svg << std::fixed << std::setprecision(1);
  svg << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << kWidth << "\" height=\"" << kHeight
      << "\" font-family=\"sans-serif\" font-size=\"11\">\n"
      << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
      << "<text x=\"" << kLeft << "\" y=\"22\" font-size=\"13\">" << title << "</text>\n"
      << "<rect x=\"" << kLeft << "\" y=\"" << kTop << "\" width=\"" << pw << "\" height=\"" << ph
      << "\" fill=\"none\" stroke=\"#999\"/>\n";
  for (double e = lo; e <= hi; e += 1) {
    svg << "<line x1=\"" << kLeft << "\" x2=\"" << kLeft + pw << "\" y1=\"" << y(std::pow(10, e))
        << "\" y2=\"" << y(std::pow(10, e)) << "\" stroke=\"#eee\"/>\n"
        << "<text x=\"" << kLeft - 8 << "\" y=\"" << y(std::pow(10, e)) + 4
        << "\" text-anchor=\"end\">1e" << static_cast<int>(e) << "</text>\n";
  }
  for (int k = 0; k <= 4; ++k) {
    const double step = max_step * k / 4;
    svg << "<text x=\"" << x(step) << "\" y=\"" << kTop + ph + 16 << "\" text-anchor=\"middle\">"
        << static_cast<long>(step) << "</text>\n";
  }
  svg << "<text x=\"" << kLeft + pw / 2 << "\" y=\"" << kHeight - 12
      << "\" text-anchor=\"middle\">step</text>\n";
  int row = 0;
  for (const auto& s : series) {
    svg << "<polyline fill=\"none\" stroke=\"" << s.colour << "\" stroke-width=\"1.5\" points=\"";
    for (const auto& [step, loss] : s.points)
      if (loss > 0 && std::isfinite(loss)) svg << x(step) << "," << y(loss) << " ";
    svg << "\"/>\n";
    const double ly = kTop + 14 + 16 * row++;
    svg << "<line x1=\"" << kLeft + pw + 12 << "\" x2=\"" << kLeft + pw + 32 << "\" y1=\"" << ly - 4
        << "\" y2=\"" << ly - 4 << "\" stroke=\"" << s.colour << "\" stroke-width=\"2\"/>\n"
        << "<text x=\"" << kLeft + pw + 38 << "\" y=\"" << ly << "\">" << s.name << "</text>\n";
  }
  svg << "</svg>\n";
  return svg.str();
}

}  // namespace fusion::tools
