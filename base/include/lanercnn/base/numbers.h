// Numbers and fields read from untrusted text (map files, recordings,
// configs): locale-free, no exceptions. A field is trimmed of ASCII white
// space (space, tab, CR, LF); a number must then be the whole field, with at
// most one leading '+'. Doubles must be finite: "nan", "inf" and values out
// of range are refused, since one of them would poison every geometric
// computation downstream.
#ifndef LANERCNN_BASE_NUMBERS_H_
#define LANERCNN_BASE_NUMBERS_H_

#include <cstdint>
#include <optional>
#include <string_view>

namespace lanercnn::base {

std::string_view TrimWhitespace(std::string_view s);

std::optional<double> ParseFiniteDouble(std::string_view s);
std::optional<int64_t> ParseInt64(std::string_view s);
// Also nullopt outside int's range.
std::optional<int> ParseInt(std::string_view s);

}  // namespace lanercnn::base

#endif  // LANERCNN_BASE_NUMBERS_H_
