// Text that came from outside (requests, map files) on its way to a log line,
// a terminal or an error message.
//
// IsValidUtf8 is the one UTF-8 rule (shortest forms only, no surrogates, at
// most U+10FFFF). EscapeControl makes any bytes safe to print: control bytes
// and bytes that are not UTF-8 become `\xNN`, so a NUL or a terminal escape
// sequence in an input file is shown, not obeyed, and the result is always
// valid UTF-8. Abbreviate bounds echoed text by bytes, cutting at a character
// boundary and saying how much was left out.
#ifndef LANERCNN_BASE_TEXT_H_
#define LANERCNN_BASE_TEXT_H_

#include <cstddef>
#include <string>
#include <string_view>

namespace lanercnn::base {

bool IsValidUtf8(std::string_view s);

// `s` with every byte below 0x20, 0x7f, and every byte that is not part of a
// valid UTF-8 sequence written as `\xNN` (and `\` itself as `\\`); tab stays
// a tab only when `keep_tabs`.
std::string EscapeControl(std::string_view s, bool keep_tabs = false);

// `s` when it has at most `max_bytes` bytes; else its longest prefix of whole
// UTF-8 characters that fits with the suffix "... (N more bytes)", the whole
// result at most max_bytes long (max_bytes below 32 is raised to 32).
std::string Abbreviate(std::string_view s, size_t max_bytes);

// Both: text from outside, safe and bounded for an error message or a log.
std::string EchoSafe(std::string_view s, size_t max_bytes);

}  // namespace lanercnn::base

#endif  // LANERCNN_BASE_TEXT_H_
