// clusters.h5 (clusters/1), read by nmf, knmf and export-textures.
#include "factor/clusters.h"
#include "harness.h"
#include "io/h5_memory.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::filesystem::path path = "clusters.h5";
  const tl::h5::MemoryImage image(path, {data, size});
  tl::fuzz::expect_clear_errors_h5([&] { (void)tl::factor::read_clusters(path); });
  return 0;
}
