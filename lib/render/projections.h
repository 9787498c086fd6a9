#pragma once
// What a renderer shows: a model judged by the sample it renders under projected light, next
// to the reference responses under the same light (relight.h), rather than response by
// response. A model can be close on average per response and still lose the tails that a
// projected texture spreads, or the other way round (docs/formats.md, "evaluation").
//
// The fixed set of projections, on the sample grid (one projector pixel per grid texel,
// values linear in [0, 1]):
//   white       every texel at 1 (the diffuse albedo's rendering)
//   stripes-2   vertical stripes, period 2 texels (one on, one off): the finest detail
//   stripes-8   vertical stripes, period 8 (four on, four off)
//   checker-8   a checkerboard of 4 x 4 squares (period 8 in both axes)
// and any images given (e.g. examples/projections/astronaut.png, a natural image), resized
// onto the grid by area averaging (relight.h, Fit::kResize), PNG decoded from sRGB.

#include <string>
#include <vector>

#include "factor/model.h"
#include "io/exr.h"
#include "io/manifest.h"
#include "render/relight.h"
#include "responses/responses.h"
#include "util/progress.h"

namespace tl::render {

struct Projection {
  std::string name;
  exr::Image light;  // W x H x 3 on the grid
};

// The fixed set above on the grid of `info`.
std::vector<Projection> standard_projections(const responses::Info& info);

// `path` (PNG or EXR, projector space) resized onto the grid, named `name`. Throws what
// read_light() throws.
Projection image_projection(const std::string& name, const fs::path& path, const responses::Info& info);

struct RelitPair {
  std::string name;
  exr::Image reference, model;  // the sample under the projection
  Comparison error;              // model against reference: ||M - R|| / ||R||, RMSE, peak
};

struct RelightEvaluation {
  std::vector<RelitPair> pairs;  // in the projections' order
  double mean_error = 0;         // mean of the relative errors
};

// Renders `model` and `reference` (same grid; tl::Error otherwise) under every projection and
// compares them. Memory: the images and one block of model rows (RelightOptions).
RelightEvaluation evaluate_relighting(const factor::Model& model, const factor::Model& reference,
                                      const std::vector<Projection>& projections,
                                      const RelightOptions& opt = {}, const Progress& progress = {});

// {"projections": [{"name", "relative_error", "rmse", "peak"}...], "mean"}: evaluation/1's
// `relighting`.
io::Json relighting_json(const RelightEvaluation& r);

}  // namespace tl::render
