// Models (model-nmf/1, model-knmf/1, model-svdga/1, model-tsvd/1, responses/1) through
// load_model, as sss-eval, relight and export-textures open them, and one modelled response.
#include <vector>

#include "factor/model.h"
#include "harness.h"
#include "io/h5_memory.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::filesystem::path path = "model.h5";
  const tl::h5::MemoryImage image(path, {data, size});
  tl::fuzz::expect_clear_errors_h5([&] {
    const auto model = tl::factor::load_model(path);
    const tl::responses::Info& info = model->info();
    if (info.window() > (1u << 20)) return;
    std::vector<float> out(info.window() * 3);
    model->response(0, 0, out);
    model->response(info.width - 1, info.height - 1, out);
    (void)model->factored_bytes();
  });
  return 0;
}
