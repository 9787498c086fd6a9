#pragma once
// The one error type the library throws.
//
// An Error says what went wrong (`what()`, naming the file, dataset or value involved) and,
// where there is one, what the user can do about it (`hint()`). Tools print both as
//   <tool>: error: <what>; <hint>
// and exit 1. UsageError is the same for bad command-line input; tools exit 2 for it.

#include <stdexcept>
#include <string>

namespace tl {

class Error : public std::runtime_error {
 public:
  explicit Error(std::string what, std::string hint = {})
      : std::runtime_error(std::move(what)), hint_(std::move(hint)) {}

  const std::string& hint() const noexcept { return hint_; }

  // "<what>; <hint>" or just "<what>".
  std::string message() const { return hint_.empty() ? what() : std::string(what()) + "; " + hint_; }

 private:
  std::string hint_;
};

class UsageError : public Error {
 public:
  using Error::Error;
};

// Quotes a path or name for messages: 'x.h5'. (Not named `quoted`: ADL would pick
// std::quoted for a non-const std::string argument.)
inline std::string quote(const std::string& s) { return "'" + s + "'"; }

}  // namespace tl
