// --params FILE: option values from a JSON object, through the same Tool every tool uses.
#include "cli/tool.h"
#include "harness.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static tl::fuzz::MemFile file("params.json");
  const std::string path = file.hold(data, size).string();
  tl::cli::Tool tool("fuzz-params", "Reads --params.");
  int count = 3;
  double scale = 1;
  std::string name;
  bool flag = false;
  std::vector<std::string> list;
  tl::Size extent{2, 2};
  tl::Rect rect{};
  tool.option("--count", count, "a bounded integer", 0, 100);
  tool.option("--scale", scale, "a number");
  tool.option("--name", name, "a string");
  tool.flag("--flag", flag, "a flag");
  tool.option("--list", list, "strings");
  tool.option("--size", extent, "W x H");
  tool.option("--rect", rect, "X,Y,W,H");
  std::string arg0 = "fuzz-params", arg1 = "--params", arg2 = path, arg3 = "-o", arg4 = "/dev/null",
              arg5 = "-q";
  char* argv[] = {arg0.data(), arg1.data(), arg2.data(), arg3.data(), arg4.data(), arg5.data()};
  (void)tool.run(6, argv, [] {});
  return 0;
}
