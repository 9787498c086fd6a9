#pragma once
// Strict, locale-independent parsing of command-line values.
//
// The whole string must be one value: "abc", "1.5x", "", " 3" and out-of-range values are
// rejected (strtod would turn "abc" into 0 and "1.5x" into 1.5). Each function throws
// tl::UsageError naming `what` (the option) and the text.

#include <cstdint>
#include <string>
#include <string_view>

#include "util/types.h"

namespace tl::cli {

std::int64_t parse_int(std::string_view text, std::string_view what, std::int64_t min,
                       std::int64_t max);
std::uint64_t parse_uint64(std::string_view text, std::string_view what);
// Finite values only: "nan" and "inf" are rejected.
double parse_double(std::string_view text, std::string_view what);
bool parse_bool(std::string_view text, std::string_view what);
// "1024x768"
Size parse_size(std::string_view text, std::string_view what);
// "x,y,w,h", or "all" for the empty Rect (meaning: everything)
Rect parse_rect(std::string_view text, std::string_view what);

}  // namespace tl::cli
