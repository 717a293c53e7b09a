#include "lanercnn/base/numbers.h"

#include <charconv>
#include <cmath>
#include <limits>
#include <system_error>

namespace lanercnn::base {
namespace {

// The field without white space and one leading '+' (from_chars refuses '+').
std::string_view NumberText(std::string_view s) {
  s = TrimWhitespace(s);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  return s;
}

template <typename T>
std::optional<T> ParseWhole(std::string_view s) {
  s = NumberText(s);
  if (s.empty()) return std::nullopt;
  T value{};
  const char* end = s.data() + s.size();
  const auto [ptr, ec] = std::from_chars(s.data(), end, value);
  if (ec != std::errc() || ptr != end) return std::nullopt;
  return value;
}

}  // namespace

std::string_view TrimWhitespace(std::string_view s) {
  constexpr std::string_view kSpace = " \t\r\n";
  const size_t b = s.find_first_not_of(kSpace);
  if (b == std::string_view::npos) return {};
  const size_t e = s.find_last_not_of(kSpace);
  return s.substr(b, e - b + 1);
}

std::optional<double> ParseFiniteDouble(std::string_view s) {
  const std::optional<double> v = ParseWhole<double>(s);
  if (!v || !std::isfinite(*v)) return std::nullopt;
  return v;
}

std::optional<int64_t> ParseInt64(std::string_view s) { return ParseWhole<int64_t>(s); }

std::optional<int> ParseInt(std::string_view s) { return ParseWhole<int>(s); }

}  // namespace lanercnn::base
