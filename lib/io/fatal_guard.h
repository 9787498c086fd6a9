#pragma once
// A clear error where a library can only crash or hang.
//
// HDF5 1.10 reads variable-length data (our string attributes) through its global heap, which
// trusts the file: a damaged heap entry makes it copy past its buffer (SIGSEGV) or loop for
// ever (found by fuzzing; docs/reliability.md), with no error a caller could catch. While a
// FatalGuard lives, a SIGSEGV or SIGBUS, or the call outliving its time limit, ends the
// process at once with "<program>: error: <what>; <hint>" on stderr and exit status 1. Outputs
// stay whole: nothing of the run has been renamed into place, and the next run sweeps its
// temporaries. A crash outside a guard is left to whatever handled it before.

#include <chrono>
#include <string>

namespace tl::io {

class FatalGuard {
 public:
  // `crashed` and `hung` are the messages' <what> for a crash and for a call past `limit`.
  FatalGuard(const std::string& crashed, const std::string& hung, const std::string& hint,
             std::chrono::milliseconds limit);
  ~FatalGuard();
  FatalGuard(const FatalGuard&) = delete;
  FatalGuard& operator=(const FatalGuard&) = delete;

 private:
  bool owner_ = false;  // the outermost guard; nested ones change nothing
};

// The limit for a read that takes microseconds unless its file is damaged: 60 s, or
// TL_READ_TIMEOUT_SECONDS when set (tests).
std::chrono::milliseconds damaged_read_limit();

}  // namespace tl::io
