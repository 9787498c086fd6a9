// OpenEXR images: HDR frames, RGB images, light images for relight.
#include "harness.h"
#include "io/exr.h"
#include "render/relight.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static tl::fuzz::MemFile file("image.exr");
  const auto& path = file.hold(data, size);
  tl::fuzz::expect_clear_errors([&] { (void)tl::exr::read(path); });
  tl::fuzz::expect_clear_errors([&] { (void)tl::render::read_light(path); });
  return 0;
}
