#pragma once
// Line and point plots drawn with OpenCV, for report.html (kernel fall-off, convergence,
// error against compression).
//
// Why not matplotlib: sss-report writes the whole report (page, pictures, plots) in one atomic
// step, and a chain's last tool should not need a second runtime to do it. OpenCV is linked
// already; these plots need axes (linear or decades), tick labels, lines, markers and a legend,
// which is all this draws. Text is OpenCV's Hershey simplex font, anti-aliased.

#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace tl::plot {

struct Series {
  std::string label;      // in the legend; empty: not listed
  std::vector<double> x;  // x[i], y[i]: a point; non-finite ones (and <= 0 on a log axis) skipped
  std::vector<double> y;
  cv::Scalar colour{40, 40, 40};  // BGR
  bool line = true;               // join the points
  bool markers = false;           // a disc at each point
  bool hollow = false;            // markers as rings
};

struct Axis {
  std::string label;
  bool log = false;  // decades
};

struct Plot {
  std::string title;
  Axis x, y;
  std::vector<Series> series;
};

// Tick values covering [lo, hi]: 1-2-5 steps (about 5 ticks) on a linear axis; on a log axis
// (lo, hi > 0) powers of ten, and 1, 2, 5 times them when the range spans two decades or
// less. The range is widened to the outer ticks (axis_range).
std::vector<double> ticks(double lo, double hi, bool log);
// [lo, hi] of the plotted points, widened to whole ticks; a single value gets a margin.
std::pair<double, double> axis_range(double lo, double hi, bool log);

// The plot as an 8-bit BGR image, width x height pixels. Throws tl::Error when no series has
// a point that can be drawn ("nothing to plot").
cv::Mat render(const Plot& p, int width = 640, int height = 400);

// Text of a tick value: "0.2", "1e-3", "2e-3", "100".
std::string tick_text(double v, bool log);

}  // namespace tl::plot
