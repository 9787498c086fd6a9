#include "report/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <opencv2/imgproc.hpp>

#include "util/error.h"

namespace tl::plot {

namespace {

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
const cv::Scalar kInk{30, 30, 30};
const cv::Scalar kGrid{225, 225, 225};

bool drawable(double v, bool log) {
  return std::isfinite(v) && (!log || v > 0);
}

// Where v lies between lo and hi along an axis, 0 at lo and 1 at hi (in decades on a log axis).
double fraction(double v, double lo, double hi, bool log) {
  const auto at = [log](double u) { return log ? std::log10(u) : u; };
  return (at(v) - at(lo)) / (at(hi) - at(lo));
}

// 1, 2 or 5 times a power of ten: the linear tick step for about `count` ticks.
double nice_step(double span, int count) {
  const double raw = span / count;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0})
    if (m * p >= raw) return m * p;
  return 10 * p;
}

void text(cv::Mat& img, const std::string& s, cv::Point at, double scale, const cv::Scalar& colour,
          int align = -1 /* -1 left, 0 centre, 1 right */, bool vcentre = true) {
  int base = 0;
  const cv::Size size = cv::getTextSize(s, kFont, scale, 1, &base);
  cv::Point p = at;
  if (align == 0) p.x -= size.width / 2;
  if (align == 1) p.x -= size.width;
  if (vcentre) p.y += size.height / 2;
  cv::putText(img, s, p, kFont, scale, colour, 1, cv::LINE_AA);
}

}  // namespace

namespace {

// On a short log axis, the 1-2-5 values of each decade; otherwise the decades alone.
std::vector<double> log_steps(double lo, double hi) {
  const int e0 = static_cast<int>(std::floor(std::log10(lo) + 1e-9));
  const int e1 = static_cast<int>(std::ceil(std::log10(hi) - 1e-9));
  const bool fine = e1 - e0 <= 2;
  std::vector<double> v;
  for (int e = e0; e <= std::max(e1, e0 + 1); ++e)
    for (double m : fine ? std::vector<double>{1, 2, 5} : std::vector<double>{1})
      v.push_back(m * std::pow(10.0, e));
  return v;
}

}  // namespace

std::pair<double, double> axis_range(double lo, double hi, bool log) {
  if (log) {
    const auto steps = log_steps(lo, hi);
    double a = steps.front(), b = steps.back();
    for (double v : steps)
      if (v <= lo * (1 + 1e-9)) a = v;
    for (auto it = steps.rbegin(); it != steps.rend(); ++it)
      if (*it >= hi * (1 - 1e-9)) b = *it;
    if (b <= a) b = *std::upper_bound(steps.begin(), steps.end(), a);
    return {a, b};
  }
  if (hi <= lo) {
    const double m = lo == 0 ? 1 : std::abs(lo) * 0.1;
    lo -= m;
    hi += m;
  }
  const double step = nice_step(hi - lo, 5);
  return {std::floor(lo / step + 1e-9) * step, std::ceil(hi / step - 1e-9) * step};
}

std::vector<double> ticks(double lo, double hi, bool log) {
  const auto [a, b] = axis_range(lo, hi, log);
  std::vector<double> t;
  if (log) {
    const auto steps = log_steps(lo, hi);
    if (steps.size() > 1 && steps[1] / steps[0] < 9) {  // 1-2-5
      for (double v : steps)
        if (v >= a * (1 - 1e-9) && v <= b * (1 + 1e-9)) t.push_back(v);
      return t;
    }
    const int e0 = static_cast<int>(std::lround(std::log10(a)));
    const int e1 = static_cast<int>(std::lround(std::log10(b)));
    // At most about eight labelled decades: every second, third... beyond that.
    const int every = std::max(1, (e1 - e0 + 7) / 8);
    for (int e = e0; e <= e1; e += every) t.push_back(std::pow(10.0, e));
    return t;
  }
  const double step = nice_step(hi - lo > 0 ? b - a : 1, 5);
  for (double v = a; v <= b + step * 1e-6; v += step)
    t.push_back(std::abs(v) < step * 1e-9 ? 0.0 : v);
  return t;
}

std::string tick_text(double v, bool log) {
  char buf[32];
  if (log) {
    const int e = static_cast<int>(std::floor(std::log10(v) + 1e-9));
    const int m = static_cast<int>(std::lround(v / std::pow(10.0, e)));
    if (e >= 0 && e <= 3)
      std::snprintf(buf, sizeof buf, "%.0f", v);
    else
      std::snprintf(buf, sizeof buf, "%de%d", m, e);
  } else {
    std::snprintf(buf, sizeof buf, "%g", v);
  }
  return buf;
}

cv::Mat render(const Plot& p, int width, int height) {
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0, y0 = x0, y1 = -x0;
  for (const auto& s : p.series)
    for (std::size_t i = 0; i < std::min(s.x.size(), s.y.size()); ++i)
      if (drawable(s.x[i], p.x.log) && drawable(s.y[i], p.y.log)) {
        x0 = std::min(x0, s.x[i]);
        x1 = std::max(x1, s.x[i]);
        y0 = std::min(y0, s.y[i]);
        y1 = std::max(y1, s.y[i]);
      }
  if (!std::isfinite(x0))
    throw Error("plot " + quote(p.title) + ": nothing to plot (no finite point" +
                    std::string(p.x.log || p.y.log ? ", or none above 0 on a log axis)" : ")"),
                "give it series with values");
  const auto [xa, xb] = axis_range(x0, x1, p.x.log);
  const auto [ya, yb] = axis_range(y0, y1, p.y.log);

  cv::Mat img(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  const cv::Rect area(78, 36, width - 78 - 18, height - 36 - 52);
  const auto px = [&](double x) { return area.x + fraction(x, xa, xb, p.x.log) * area.width; };
  const auto py = [&](double y) {
    return area.y + area.height - fraction(y, ya, yb, p.y.log) * area.height;
  };
  const auto point = [&](double x, double y) {
    return cv::Point(static_cast<int>(std::lround(px(x))), static_cast<int>(std::lround(py(y))));
  };

  // Grid and tick labels.
  for (double t : ticks(x0, x1, p.x.log)) {
    const int x = static_cast<int>(std::lround(px(t)));
    cv::line(img, {x, area.y}, {x, area.y + area.height}, kGrid, 1);
    text(img, tick_text(t, p.x.log), {x, area.y + area.height + 14}, 0.42, kInk, 0);
  }
  for (double t : ticks(y0, y1, p.y.log)) {
    const int y = static_cast<int>(std::lround(py(t)));
    cv::line(img, {area.x, y}, {area.x + area.width, y}, kGrid, 1);
    text(img, tick_text(t, p.y.log), {area.x - 6, y}, 0.42, kInk, 1);
  }
  cv::rectangle(img, area, kInk, 1);
  text(img, p.title, {width / 2, 16}, 0.55, kInk, 0);
  text(img, p.x.label, {area.x + area.width / 2, height - 14}, 0.48, kInk, 0);
  // The y label, written sideways.
  if (!p.y.label.empty()) {
    int base = 0;
    const cv::Size size = cv::getTextSize(p.y.label, kFont, 0.48, 1, &base);
    cv::Mat label(size.height + base + 4, size.width + 4, CV_8UC3, cv::Scalar(255, 255, 255));
    cv::putText(label, p.y.label, {2, size.height + 2}, kFont, 0.48, kInk, 1, cv::LINE_AA);
    cv::rotate(label, label, cv::ROTATE_90_COUNTERCLOCKWISE);
    const int top = std::max(0, area.y + area.height / 2 - label.rows / 2);
    if (top + label.rows <= img.rows && label.cols + 4 <= img.cols)
      label.copyTo(img(cv::Rect(4, top, label.cols, label.rows)));
  }

  // Series, clipped to the plot area.
  cv::Mat inside = img(area);
  const cv::Point shift(-area.x, -area.y);
  for (const auto& s : p.series) {
    std::vector<cv::Point> pts;
    for (std::size_t i = 0; i < std::min(s.x.size(), s.y.size()); ++i)
      if (drawable(s.x[i], p.x.log) && drawable(s.y[i], p.y.log))
        pts.push_back(point(s.x[i], s.y[i]) + shift);
    if (s.line && pts.size() > 1) cv::polylines(inside, pts, false, s.colour, 2, cv::LINE_AA);
    if (s.markers)
      for (const auto& q : pts)
        cv::circle(inside, q, 5, s.colour, s.hollow ? 2 : cv::FILLED, cv::LINE_AA);
  }

  // Legend, top right inside the area.
  std::vector<const Series*> listed;
  for (const auto& s : p.series)
    if (!s.label.empty()) listed.push_back(&s);
  if (!listed.empty()) {
    int w = 0;
    for (const auto* s : listed) {
      int base = 0;
      w = std::max(w, cv::getTextSize(s->label, kFont, 0.42, 1, &base).width);
    }
    const int row = 17;
    const cv::Rect box(area.x + area.width - w - 46, area.y + 6, w + 40,
                       row * static_cast<int>(listed.size()) + 8);
    cv::rectangle(img, box, cv::Scalar(255, 255, 255), cv::FILLED);
    cv::rectangle(img, box, kGrid, 1);
    for (std::size_t i = 0; i < listed.size(); ++i) {
      const int y = box.y + 12 + row * static_cast<int>(i);
      const auto& s = *listed[i];
      if (s.line) cv::line(img, {box.x + 6, y}, {box.x + 26, y}, s.colour, 2, cv::LINE_AA);
      if (s.markers)
        cv::circle(img, {box.x + 16, y}, 4, s.colour, s.hollow ? 2 : cv::FILLED, cv::LINE_AA);
      text(img, s.label, {box.x + 32, y}, 0.42, kInk);
    }
  }
  return img;
}

}  // namespace tl::plot
