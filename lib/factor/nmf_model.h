#pragma once
// Peers et al. 2006's factored model, as written by nmf (model-nmf/1, see factor/model.h).

#include <filesystem>
#include <memory>

#include "factor/model.h"

namespace tl::factor {

// Opens a model-nmf/1 file; tl::Error naming the file and what is wrong otherwise.
std::unique_ptr<Model> load_nmf_model(const std::filesystem::path& path);

}  // namespace tl::factor
