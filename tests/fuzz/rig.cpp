// Rig descriptions (rig/1 JSON), read by rig-sim and cam-bracket.
#include "harness.h"
#include "sim/rig.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static tl::fuzz::MemFile file("rig.json");
  const auto& path = file.hold(data, size);
  tl::fuzz::expect_clear_errors([&] { (void)tl::sim::read_rig(path); });
  return 0;
}
