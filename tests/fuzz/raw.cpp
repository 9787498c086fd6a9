// Raw brackets (raw/1), written by cam-bracket, read by black-level and hdr-merge.
#include "acquire/raw.h"
#include "harness.h"
#include "io/h5_memory.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::filesystem::path path = "raw.h5";
  const tl::h5::MemoryImage image(path, {data, size});
  tl::fuzz::expect_clear_errors_h5([&] { (void)tl::acquire::read_raw(path); });
  return 0;
}
