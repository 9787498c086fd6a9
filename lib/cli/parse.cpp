#include "cli/parse.h"

#include <charconv>
#include <cmath>
#include <vector>

#include "util/error.h"

namespace tl::cli {
namespace {

[[noreturn]] void reject(std::string_view text, std::string_view what, std::string_view expected) {
  throw UsageError(std::string(what) + ": " + quote(std::string(text)) + " is not " +
                   std::string(expected));
}

std::vector<std::string_view> split(std::string_view s, char sep) {
  std::vector<std::string_view> parts;
  std::size_t start = 0;
  for (;;) {
    const std::size_t at = s.find(sep, start);
    parts.push_back(s.substr(start, at - start));
    if (at == std::string_view::npos) return parts;
    start = at + 1;
  }
}

}  // namespace

std::int64_t parse_int(std::string_view text, std::string_view what, std::int64_t min,
                       std::int64_t max) {
  std::int64_t v = 0;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, v);
  if (text.empty() || ec == std::errc::invalid_argument || ptr != end)
    reject(text, what, "a whole number");
  if (ec == std::errc::result_out_of_range || v < min || v > max)
    throw UsageError(std::string(what) + ": " + std::string(text) + " is out of range [" +
                     std::to_string(min) + ", " + std::to_string(max) + "]");
  return v;
}

std::uint64_t parse_uint64(std::string_view text, std::string_view what) {
  std::uint64_t v = 0;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, v);
  if (text.empty() || ec == std::errc::invalid_argument || ptr != end)
    reject(text, what, "a non-negative whole number");
  if (ec == std::errc::result_out_of_range)
    throw UsageError(std::string(what) + ": " + std::string(text) + " is out of range");
  return v;
}

double parse_double(std::string_view text, std::string_view what) {
  double v = 0;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, v);
  if (text.empty() || ec == std::errc::invalid_argument || ptr != end)
    reject(text, what, "a number");
  if (ec == std::errc::result_out_of_range || !std::isfinite(v))
    throw UsageError(std::string(what) + ": " + std::string(text) + " is not a finite number");
  return v;
}

bool parse_bool(std::string_view text, std::string_view what) {
  if (text == "true" || text == "1" || text == "yes" || text == "on") return true;
  if (text == "false" || text == "0" || text == "no" || text == "off") return false;
  reject(text, what, "true or false");
}

Size parse_size(std::string_view text, std::string_view what) {
  const auto parts = split(text, 'x');
  if (parts.size() != 2) reject(text, what, "a size WIDTHxHEIGHT (e.g. 1024x768)");
  return {static_cast<int>(parse_int(parts[0], what, 1, 1 << 20)),
          static_cast<int>(parse_int(parts[1], what, 1, 1 << 20))};
}

Rect parse_rect(std::string_view text, std::string_view what) {
  if (text == "all") return {};
  const auto parts = split(text, ',');
  if (parts.size() != 4) reject(text, what, "a rectangle X,Y,WIDTH,HEIGHT (e.g. 0,0,640,480) or all");
  return {static_cast<int>(parse_int(parts[0], what, -(1 << 20), 1 << 20)),
          static_cast<int>(parse_int(parts[1], what, -(1 << 20), 1 << 20)),
          static_cast<int>(parse_int(parts[2], what, 1, 1 << 20)),
          static_cast<int>(parse_int(parts[3], what, 1, 1 << 20))};
}

}  // namespace tl::cli
