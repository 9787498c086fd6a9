#include "util/clones.h"

#include <gtest/gtest.h>

#if defined(TL_CLONE_TARGET)
namespace {

// Two versions of one function, dispatched at load time as TL_CLONES's are (the same target
// string, the same resolver): each says which it is.
__attribute__((target("default"))) int chosen() {
  return 0;
}
__attribute__((target(TL_CLONE_TARGET))) int chosen() {
  return 3;
}

TEST(Clones, TheWideVersionIsChosenWhereverTheCpuHasItsFeatures) {
  __builtin_cpu_init();
  EXPECT_EQ(chosen(), __builtin_cpu_supports("x86-64-v3") ? 3 : 0)
      << "the resolver of " TL_CLONE_TARGET " does not follow the CPU's features";
}

}  // namespace
#endif
