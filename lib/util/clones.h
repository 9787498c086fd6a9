#pragma once
// TL_CLONES before a function builds it for AVX2 and FMA (x86-64-v3) as well as the baseline,
// the CPU's best chosen at load time (GCC's function multiversioning): the library is not built
// for one CPU (-march=native is an option, TL_NATIVE). The target is "arch=x86-64-v3", not
// "arch=haswell": the resolver tests the latter against the CPU's model, not its features, and
// picks the baseline on every later Intel CPU (clones_test.cpp checks the choice).
// Put it on the function holding the hot loop, not on one holding an OpenMP region (the
// region's body is outlined and called by pointer, which reaches the baseline).
#if defined(__x86_64__) && !defined(TL_NO_CLONES)
#define TL_CLONE_TARGET "arch=x86-64-v3"
#define TL_CLONES __attribute__((target_clones(TL_CLONE_TARGET, "default")))
#else
#define TL_CLONES
#endif
