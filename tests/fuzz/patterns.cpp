// patterns.json (patterns/1), read by cam-bracket and extract-responses.
#include "acquire/patterns.h"
#include "harness.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static tl::fuzz::MemFile file("patterns.json");
  const auto& path = file.hold(data, size);
  tl::fuzz::expect_clear_errors([&] {
    const tl::io::Json doc = tl::io::read_manifest(path, "patterns");
    const tl::acquire::PatternSet set = tl::acquire::pattern_set_from_json(doc, path.string());
    for (const auto& p : set.patterns) (void)set.find(p.id);
  });
  return 0;
}
