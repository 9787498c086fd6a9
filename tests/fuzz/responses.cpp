// responses.h5 (responses/1): the reader every factorisation and evaluation tool opens, and
// a read of its first and last rows.
#include <vector>

#include "harness.h"
#include "io/h5_memory.h"
#include "responses/responses.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::filesystem::path path = "responses.h5";
  const tl::h5::MemoryImage image(path, {data, size});
  tl::fuzz::expect_clear_errors_h5([&] {
    const tl::responses::Reader r(path);
    const tl::responses::Info& info = r.info();
    if (info.row_floats() > (1u << 22)) return;  // a real file this wide is not a fuzz input
    std::vector<float> row(info.row_floats());
    r.read_rows(0, 1, row);
    r.read_rows(info.height - 1, 1, row);
    (void)r.valid();
  });
  return 0;
}
