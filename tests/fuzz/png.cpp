// PNG images: projector patterns (cam-bracket) and light images (relight, sRGB or linear).
#include "acquire/patterns.h"
#include "harness.h"
#include "render/relight.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static tl::fuzz::MemFile file("image.png");
  const auto& path = file.hold(data, size);
  tl::fuzz::expect_clear_errors([&] { (void)tl::acquire::read_pattern_image(path, {80, 64}); });
  for (auto decode : {tl::render::PngDecode::kSrgb, tl::render::PngDecode::kLinear})
    tl::fuzz::expect_clear_errors([&] { (void)tl::render::read_light(path, decode); });
  return 0;
}
