#pragma once
// Denormal floats flushed to zero on the calling thread for a scope (x86 MXCSR FTZ and DAZ).
//
// Multiplicative updates drive many factor entries towards zero, through the denormal range
// (below 1.2e-38), where every float operation that touches one costs tens to hundreds of
// cycles: nmf's iterations slowed down about fivefold between the 100th and the 1000th. Values
// that small carry nothing at these factors' scales (entries are O(1e-3) to O(1)), so they
// are read and written as zero instead. Per thread: an OpenMP region sets it in every thread
// of its team (a guard at the top of the region) so the results do not depend on which thread
// computed what; the guard restores the previous mode, so nothing outside the scope changes.
// A no-op where SSE is not available.

#if defined(__SSE__)
#include <xmmintrin.h>
#endif

namespace tl {

class DenormalsAsZero {
 public:
#if defined(__SSE__)
  DenormalsAsZero() : saved_(_mm_getcsr()) { _mm_setcsr(saved_ | kFlushToZero | kDenormalsAreZero); }
  ~DenormalsAsZero() { _mm_setcsr(saved_); }
#else
  DenormalsAsZero() = default;
#endif
  DenormalsAsZero(const DenormalsAsZero&) = delete;
  DenormalsAsZero& operator=(const DenormalsAsZero&) = delete;

 private:
#if defined(__SSE__)
  static constexpr unsigned kFlushToZero = 0x8000, kDenormalsAreZero = 0x0040;
  unsigned saved_;
#endif
};

}  // namespace tl
