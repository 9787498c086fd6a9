#pragma once
// TL_CLONES before a function builds it for AVX2 (arch=haswell) as well as the baseline, the
// CPU's best chosen at load time (GCC's function multiversioning): the library is not built for
// one CPU (-march=native is an option, TL_NATIVE). Put it on the function holding the hot loop,
// not on one holding an OpenMP region (the region's body is outlined and not cloned).
#if defined(__x86_64__) && !defined(TL_NO_CLONES)
#define TL_CLONES __attribute__((target_clones("arch=haswell", "default")))
#else
#define TL_CLONES
#endif
