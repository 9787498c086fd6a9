// homography-fit's calibration (homography/2 JSON), read by extract-responses and relight.
#include "geometry/homography.h"
#include "harness.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static tl::fuzz::MemFile file("homography.json");
  const auto& path = file.hold(data, size);
  tl::fuzz::expect_clear_errors([&] { (void)tl::geometry::read_calibration(path); });
  return 0;
}
