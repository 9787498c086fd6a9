// tl-responses-fixture: inputs for the CLI suites that no tool writes (test support only).
//   tl-responses-fixture poison IN.h5 OUT.h5 nan|inf|negative
//       IN's responses with one bad value at the centre of the grid's middle point
//   tl-responses-fixture clusters IN.h5 OUT.h5 [CELLS] [--kernel-size K] [--grid WxH]
//       a clusters.h5 for IN: CELLS x CELLS checkerboard labels (default 1: one cluster) with
//       their mean kernels; --kernel-size or --grid give a file for another kernel or grid
//       (flat kernels), to test that mismatches are refused
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "factor/clusters.h"
#include "responses/responses.h"
#include "util/error.h"

using namespace tl;

namespace {

int usage() {
  std::fprintf(stderr,
               "usage: tl-responses-fixture poison IN.h5 OUT.h5 nan|inf|negative\n"
               "       tl-responses-fixture clusters IN.h5 OUT.h5 [CELLS] [--kernel-size K] "
               "[--grid WxH]\n");
  return 2;
}

void poison(const std::string& in, const std::string& out, const std::string& kind) {
  const responses::Reader r(in);
  const responses::Info& info = r.info();
  std::vector<float> rows(info.row_floats() * info.height);
  r.read_rows(0, info.height, rows);
  const float bad = kind == "nan"   ? std::numeric_limits<float>::quiet_NaN()
                    : kind == "inf" ? std::numeric_limits<float>::infinity()
                                    : -1.0f;
  const std::size_t point = std::size_t(info.height / 2) * info.width + info.width / 2;
  rows[point * info.window() * 3 + responses::window_index(info.kernel_size, 0, 0, 1)] = bad;
  responses::Writer w(out, info);
  w.write_rows(0, info.height, rows, r.valid());
  w.commit();
}

void clusters(const std::string& in, const std::string& out, int cells, int kernel_size, int width,
              int height) {
  const responses::Reader r(in);
  const responses::Info& info = r.info();
  factor::Clusters c;
  c.width = width ? width : info.width;
  c.height = height ? height : info.height;
  c.kernel_size = kernel_size ? kernel_size : info.kernel_size;
  c.count = cells == 1 ? 1 : 2;
  c.kernel_mode = "mean";
  c.eps = 1e-4;
  c.feature_size = 1;
  for (int y = 0; y < c.height; ++y)
    for (int x = 0; x < c.width; ++x)
      c.labels.push_back(c.count == 1 ? 0 : (x * cells / c.width + y * cells / c.height) % 2);
  const bool same =
      c.width == info.width && c.height == info.height && c.kernel_size == info.kernel_size;
  c.kernels = same ? factor::cluster_kernels(r, c.labels, c.count, "mean", c.eps)
                   : std::vector<float>(c.count * c.kernel_floats(), 1.0f);
  c.features.assign(c.points(), 0.0f);
  factor::write_clusters(out, c);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 4) return usage();
  const std::string command = argv[1];
  try {
    if (command == "poison" && argc == 5) {
      poison(argv[2], argv[3], argv[4]);
      return 0;
    }
    if (command == "clusters") {
      int cells = 1, k = 0, w = 0, h = 0;
      for (int i = 4; i < argc; ++i) {
        if (!std::strcmp(argv[i], "--kernel-size") && i + 1 < argc) {
          k = std::stoi(argv[++i]);
        } else if (!std::strcmp(argv[i], "--grid") && i + 1 < argc) {
          if (std::sscanf(argv[++i], "%dx%d", &w, &h) != 2) return usage();
        } else {
          cells = std::stoi(argv[i]);
        }
      }
      clusters(argv[2], argv[3], cells, k, w, h);
      return 0;
    }
  } catch (const Error& e) {
    std::fprintf(stderr, "tl-responses-fixture: error: %s\n", e.message().c_str());
    return 1;
  } catch (const std::exception& e) {  // a number that does not parse
    std::fprintf(stderr, "tl-responses-fixture: error: %s\n", e.what());
    return usage();
  }
  return usage();
}
