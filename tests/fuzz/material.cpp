// Material descriptions (material/1 JSON), read by rig-sim truth, with and without a preset.
#include "harness.h"
#include "sim/material.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static tl::fuzz::MemFile file("material.json");
  const auto& path = file.hold(data, size);
  for (const char* preset : {"", "small", "paper"})
    tl::fuzz::expect_clear_errors([&] { (void)tl::sim::load_material(path, preset); });
  return 0;
}
