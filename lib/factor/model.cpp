#include "factor/model.h"

#include <exception>
#include <limits>

#include "util/error.h"

namespace tl::factor {

void Model::rows(int y0, int n, std::span<float> out) const {
  const responses::Info& i = info();
  if (y0 < 0 || n < 0 || y0 + n > i.height)
    throw Error("internal: model rows [" + std::to_string(y0) + ", " + std::to_string(y0 + n) +
                ") outside the grid of " + std::to_string(i.height) + " rows");
  if (out.size() != i.row_floats() * std::size_t(n))
    throw Error("internal: model row block of the wrong size");
  const std::size_t per_point = i.window() * 3;
  const long points = long(n) * i.width;
  // An exception must not leave an OpenMP region. Every point still runs after a failure and
  // the failure of the first point wins, so the message does not depend on thread timing.
  long first_failed = std::numeric_limits<long>::max();
  std::exception_ptr failure;
#pragma omp parallel for schedule(dynamic, 16)
  for (long p = 0; p < points; ++p) {
    try {
      response(int(p % i.width), y0 + int(p / i.width), out.subspan(p * per_point, per_point));
    } catch (...) {
#pragma omp critical(tl_factor_model_rows)
      if (p < first_failed) {
        first_failed = p;
        failure = std::current_exception();
      }
    }
  }
  if (failure) std::rethrow_exception(failure);
}

}  // namespace tl::factor
