// load_model: the one place that maps a file's kind to the Model that reads it. Each model
// kind's reader lives with the tool that writes it; this file only dispatches.
#include <string>

#include "factor/model.h"
#include "factor/nmf_model.h"
#include "factor/responses_model.h"
#include "factor/svdga_model.h"
#include "factor/tsvd.h"
#include "io/h5.h"
#include "util/error.h"

namespace tl::factor {

std::unique_ptr<Model> load_model(const std::filesystem::path& path) {
  const std::string name = quote(path.string());
  const std::string models =
      "pass a responses.h5, model-nmf.h5, model-knmf.h5, model-tsvd.h5 or model-svdga.h5";
  std::string schema;
  {
    const h5::File file = h5::File::open(path);
    if (!file.has("schema"))
      throw Error(name + " has no 'schema' attribute, so it is not a translucent model", models);
    schema = file.get_string("schema");
  }
  if (schema == "responses/1") return std::make_unique<ResponsesModel>(path);
  if (schema == "model-nmf/1" || schema == "model-knmf/1") return load_nmf_model(path);
  if (schema == "model-svdga/1") return load_svdga_model(path);
  if (schema == "model-tsvd/1") return load_tsvd_model(path);
  if (schema.rfind("model-", 0) == 0)
    throw Error(
        name + " is a " + schema +
            " file; this build reads responses/1, model-nmf/1, model-knmf/1, model-svdga/1 and "
            "model-tsvd/1 models",
        "use a translucent build that includes the tool which wrote it");
  throw Error(name + " is a " + schema + " file, not a model", models);
}

std::size_t matched_bytes(const std::filesystem::path& match, const responses::Info& info,
                          const std::filesystem::path& responses) {
  const auto other = load_model(match);
  const responses::Info& o = other->info();
  if (o.width != info.width || o.height != info.height || o.kernel_size != info.kernel_size)
    throw Error(quote(match.string()) + " models a " + std::to_string(o.width) + "x" +
                    std::to_string(o.height) + " grid with K = " + std::to_string(o.kernel_size) +
                    ", " + quote(responses.string()) + " is " + std::to_string(info.width) + "x" +
                    std::to_string(info.height) + " with K = " + std::to_string(info.kernel_size),
                "match a model fitted to these responses");
  return other->factored_bytes();
}

MatchedSize match_size(const std::filesystem::path& match, const responses::Info& info,
                       const std::filesystem::path& responses,
                       const std::function<int(std::size_t)>& size_for,
                       std::size_t smallest_bytes, const std::string& smallest,
                       const std::string& option) {
  MatchedSize m;
  m.bytes = matched_bytes(match, info, responses);
  m.size = size_for(m.bytes);
  if (m.size < 1)
    throw Error(quote(match.string()) + " takes " + std::to_string(m.bytes) + " bytes, less than " +
                    smallest + " (" + std::to_string(smallest_bytes) + " bytes)",
                "pass " + option + " to choose it yourself");
  return m;
}

}  // namespace tl::factor
