#include "factor/svdga_transform.h"

#include <cmath>

#include "util/error.h"

namespace tl::factor {

int Transform::gene_count(int id) {
  switch (id) {
    case 0: return 0;
    case 1: return 3;
    case 2: return 2;
    case 3: return 6;
  }
  throw Error("unknown transform ID " + std::to_string(id), "use 0, 1, 2 or 3 (docs/svd-ga.md)");
}

std::vector<std::string> Transform::gene_names(int id) {
  switch (gene_count(id)) {
    case 3: return {"a_s[R]", "a_s[G]", "a_s[B]"};
    case 2: return {"a_d", "a_s"};
    case 6: return {"a_s[R]", "a_s[G]", "a_s[B]", "range[R]", "range[G]", "range[B]"};
  }
  return {};
}

bool Transform::IsValid(std::string* error) const {
  auto fail = [error](std::string m) {
    *error = std::move(m);
    return false;
  };
  if (id < 0 || id > 3)
    return fail("unknown transform ID " + std::to_string(id) + " (0, 1, 2 or 3)");
  if (int(genes.size()) != gene_count(id))
    return fail("transform ID" + std::to_string(id) + " takes " + std::to_string(gene_count(id)) +
                " genes, got " + std::to_string(genes.size()));
  const int scales = id == 3 ? 3 : int(genes.size());
  for (int g = 0; g < scales; ++g)
    if (!std::isfinite(genes[g]) || !(genes[g] > 0))
      return fail("gene " + gene_names(id)[g] + " must be finite and positive");
  for (int g = scales; g < int(genes.size()); ++g)
    if (!std::isfinite(genes[g]) || genes[g] < 0)
      return fail("gene " + gene_names(id)[g] + " must be finite and non-negative");
  for (double m : channel_max)
    if (!std::isfinite(m) || !(m > 0)) return fail("channel maxima must be finite and positive");
  return true;
}

Transform::Coefficients Transform::coefficients(int c, int kernel_size) const {
  const int h = kernel_size / 2, n = kernel_size * kernel_size;
  Coefficients k{std::vector<std::uint8_t>(n, 0), std::vector<float>(n, 0.0f),
                 std::vector<float>(n, 1.0f)};
  for (int dy = -h; dy <= h; ++dy)
    for (int dx = -h; dx <= h; ++dx) {
      const int d = (dy + h) * kernel_size + (dx + h);
      switch (id) {
        case 1:
          k.log[d] = 1, k.gain[d] = float(1 / genes[c]);
          break;
        case 2:
          k.log[d] = 1, k.lb[d] = float(std::log(genes[0]));
          k.gain[d] = float(1 / (genes[1] * genes[0]));
          break;
        case 3:
          if (std::sqrt(double(dx * dx + dy * dy)) <= genes[3 + c])
            k.gain[d] = float(1 / channel_max[c]);
          else
            k.log[d] = 1, k.gain[d] = float(1 / (genes[c] * channel_max[c]));
          break;
        default:
          break;
      }
    }
  return k;
}

double Transform::forward(double r, int c, int dx, int dy) const {
  switch (id) {
    case 1: return std::log1p(r / genes[c]);
    case 2: return std::log(genes[0]) + std::log1p(r / (genes[1] * genes[0]));
    case 3:
      if (std::sqrt(double(dx * dx + dy * dy)) <= genes[3 + c]) return r / channel_max[c];
      return std::log1p(r / (genes[c] * channel_max[c]));
  }
  return r;
}

double Transform::inverse(double t, int c, int dx, int dy) const {
  switch (id) {
    case 1: return genes[c] * std::expm1(t);
    case 2: return genes[1] * genes[0] * std::expm1(t - std::log(genes[0]));
    case 3:
      if (std::sqrt(double(dx * dx + dy * dy)) <= genes[3 + c]) return t * channel_max[c];
      return genes[c] * channel_max[c] * std::expm1(t);
  }
  return t;
}

// The loops below run over the whole data matrix once per fitness evaluation, so they are
// the cost the search pays besides the rank-K fit: float32, and log1p/expm1 so that the
// small values of the tails keep their relative precision.
void forward_row(const Transform::Coefficients& k, std::span<float> row) {
  for (std::size_t d = 0; d < row.size(); ++d) {
    const float lin = k.gain[d] * row[d];
    row[d] = k.log[d] ? k.lb[d] + std::log1p(lin) : lin;
  }
}

void inverse_row(const Transform::Coefficients& k, std::span<float> row) {
  for (std::size_t d = 0; d < row.size(); ++d)
    row[d] = (k.log[d] ? std::expm1(row[d] - k.lb[d]) : row[d]) / k.gain[d];
}

}  // namespace tl::factor
