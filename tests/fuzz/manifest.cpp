// Manifests: any kind, any version, as every tool reads its inputs' manifests (and the outputs
// they list, as the restat logic does).
#include "harness.h"
#include "io/manifest.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static tl::fuzz::MemFile file("in.h5.json");
  const auto& path = file.hold(data, size);
  for (const char* kind : {"responses", "patterns", "raw", "model-nmf"})
    tl::fuzz::expect_clear_errors([&] {
      const tl::io::Json doc = tl::io::read_manifest(path, kind, 2);
      (void)doc;
      (void)tl::io::manifest_outputs(path, kind);
    });
  return 0;
}
