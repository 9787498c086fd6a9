// Black levels (black/1), written by black-level, read by hdr-merge.
#include "harness.h"
#include "io/h5_memory.h"
#include "hdr/black.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::filesystem::path path = "black.h5";
  const tl::h5::MemoryImage image(path, {data, size});
  tl::fuzz::expect_clear_errors_h5([&] { (void)tl::hdr::read_black(path); });
  return 0;
}
