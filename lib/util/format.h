#pragma once
// Numbers in messages: the shortest of fixed or scientific with 6 significant digits ("%g"),
// whatever the locale (a decimal comma would break messages that name a field's value).

#include <charconv>
#include <string>

namespace tl {

inline std::string format_number(double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general, 6);
  return std::string(buf, r.ptr);
}

}  // namespace tl
