#include "render/projections.h"

#include <functional>

#include "util/error.h"

namespace tl::render {
namespace {

Projection pattern(const std::string& name, const responses::Info& info,
                   const std::function<bool(int, int)>& on) {
  Projection p{name, exr::Image(info.width, info.height, 3)};
  for (int y = 0; y < info.height; ++y)
    for (int x = 0; x < info.width; ++x)
      for (int c = 0; c < 3; ++c) p.light.at(x, y, c) = on(x, y) ? 1.0f : 0.0f;
  return p;
}

}  // namespace

std::vector<Projection> standard_projections(const responses::Info& info) {
  return {pattern("white", info, [](int, int) { return true; }),
          pattern("stripes-2", info, [](int x, int) { return x % 2 == 0; }),
          pattern("stripes-8", info, [](int x, int) { return x % 8 < 4; }),
          pattern("checker-8", info, [](int x, int y) { return (x / 4 + y / 4) % 2 == 0; })};
}

Projection image_projection(const std::string& name, const fs::path& path, const responses::Info& info) {
  return {name, light_on_grid(read_light(path), info, Fit::kResize)};
}

RelightEvaluation evaluate_relighting(const factor::Model& model, const factor::Model& reference,
                                      const std::vector<Projection>& projections, const RelightOptions& opt,
                                      const Progress& progress) {
  const responses::Info& a = model.info();
  const responses::Info& b = reference.info();
  if (a.width != b.width || a.height != b.height || a.kernel_size != b.kernel_size)
    throw Error("the model and the reference cover different grids or kernel sizes",
                "relight a model with the responses it was fitted to");
  if (projections.empty()) throw Error("internal: no projection to relight with");
  RelightEvaluation out;
  const double steps = 2.0 * double(projections.size());
  double sum = 0;
  for (std::size_t i = 0; i < projections.size(); ++i) {
    const Projection& p = projections[i];
    RelitPair pair{p.name, relight(reference, p.light, opt, scaled(progress, 2 * i / steps, (2 * i + 1) / steps)),
                   relight(model, p.light, opt, scaled(progress, (2 * i + 1) / steps, (2 * i + 2) / steps)), {}};
    pair.error = compare(pair.model, pair.reference);
    sum += pair.error.relative_error;
    out.pairs.push_back(std::move(pair));
  }
  out.mean_error = sum / double(projections.size());
  return out;
}

io::Json relighting_json(const RelightEvaluation& r) {
  io::Json list = io::Json::array();
  for (const auto& p : r.pairs)
    list.push_back({{"name", p.name},
                    {"relative_error", p.error.relative_error},
                    {"rmse", p.error.rmse},
                    {"peak", p.error.peak}});
  return {{"projections", list}, {"mean", r.mean_error}};
}

}  // namespace tl::render
