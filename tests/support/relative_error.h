#pragma once
// Relative-error figures of an image against its ground truth, for the virtual-rig tests
// (lib/hdr/front_end_test.cpp and tl-rig-truth compare).

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace tl::test_support {

struct RelativeErrors {
  double median = 0, p95 = 0;  // of |got - truth| / truth
  double bias = 0;             // median of (got - truth) / truth
  std::size_t pixels = 0;      // values compared
};

// |got - truth| / truth over the values where `use` is set (empty: all) and the truth exceeds
// `above` times the largest truth among them. Quantiles are nearest-rank.
inline RelativeErrors relative_errors(const std::vector<float>& got,
                                      const std::vector<float>& truth,
                                      const std::vector<std::uint8_t>& use = {},
                                      double above = 0.01) {
  auto used = [&](std::size_t i) { return use.empty() || use[i]; };
  float top = 0;
  for (std::size_t i = 0; i < truth.size(); ++i)
    if (used(i)) top = std::max(top, truth[i]);
  std::vector<double> rel, signed_rel;
  for (std::size_t i = 0; i < truth.size(); ++i)
    if (used(i) && truth[i] > above * top) signed_rel.push_back((got[i] - truth[i]) / truth[i]);
  for (double r : signed_rel) rel.push_back(std::abs(r));
  RelativeErrors e;
  e.pixels = rel.size();
  if (rel.empty()) return e;
  auto at = [](std::vector<double>& v, double q) {
    auto k = v.begin() + static_cast<std::ptrdiff_t>(q * double(v.size() - 1));
    std::nth_element(v.begin(), k, v.end());
    return *k;
  };
  e.median = at(rel, 0.5);
  e.p95 = at(rel, 0.95);
  e.bias = at(signed_rel, 0.5);
  return e;
}

}  // namespace tl::test_support
