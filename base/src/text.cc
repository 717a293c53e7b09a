#include "lanercnn/base/text.h"

#include <algorithm>
#include <cstdint>

#include "absl/strings/str_format.h"

namespace lanercnn::base {
namespace {

// The length of the valid UTF-8 sequence starting at s[i], or 0.
size_t Utf8SequenceLength(std::string_view s, size_t i) {
  const auto c = static_cast<unsigned char>(s[i]);
  if (c < 0x80) return 1;
  size_t extra = 0;
  uint32_t cp = 0;
  if ((c & 0xE0) == 0xC0) {
    extra = 1;
    cp = c & 0x1F;
  } else if ((c & 0xF0) == 0xE0) {
    extra = 2;
    cp = c & 0x0F;
  } else if ((c & 0xF8) == 0xF0) {
    extra = 3;
    cp = c & 0x07;
  } else {
    return 0;
  }
  if (i + extra >= s.size()) return 0;
  for (size_t k = 1; k <= extra; ++k) {
    const auto d = static_cast<unsigned char>(s[i + k]);
    if ((d & 0xC0) != 0x80) return 0;
    cp = (cp << 6) | (d & 0x3F);
  }
  const bool overlong = (extra == 1 && cp < 0x80) || (extra == 2 && cp < 0x800) ||
                        (extra == 3 && cp < 0x10000);
  if (overlong || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF)) return 0;
  return extra + 1;
}

}  // namespace

bool IsValidUtf8(std::string_view s) {
  for (size_t i = 0; i < s.size();) {
    const size_t n = Utf8SequenceLength(s, i);
    if (n == 0) return false;
    i += n;
  }
  return true;
}

namespace {

// Appends the escaped form of the character at s[i] to `out`; returns the
// number of input bytes it covers.
size_t AppendEscaped(std::string_view s, size_t i, bool keep_tabs, std::string& out) {
  const auto c = static_cast<unsigned char>(s[i]);
  const size_t n = Utf8SequenceLength(s, i);
  if (n == 0 || c < 0x20 || c == 0x7f) {
    if (c == '\t' && keep_tabs) {
      out += '\t';
    } else {
      out += absl::StrFormat("\\x%02x", c);
    }
    return 1;
  }
  if (c == '\\') {
    out += "\\\\";
  } else {
    out.append(s.data() + i, n);
  }
  return n;
}

}  // namespace

std::string EscapeControl(std::string_view s, bool keep_tabs) {
  std::string out;
  out.reserve(s.size());
  for (size_t i = 0; i < s.size();) i += AppendEscaped(s, i, keep_tabs, out);
  return out;
}

namespace {

std::string OmittedSuffix(size_t bytes) { return absl::StrFormat("... (%d more bytes)", bytes); }

}  // namespace

std::string Abbreviate(std::string_view s, size_t max_bytes) {
  max_bytes = std::max<size_t>(max_bytes, 32);
  if (s.size() <= max_bytes) return std::string(s);
  // The suffix's width depends on the count; size it for the whole input.
  size_t keep = max_bytes - OmittedSuffix(s.size()).size();
  // Back up to a character boundary (never inside a continuation byte).
  while (keep > 0 && (static_cast<unsigned char>(s[keep]) & 0xC0) == 0x80) --keep;
  return std::string(s.substr(0, keep)) + OmittedSuffix(s.size() - keep);
}

std::string EchoSafe(std::string_view s, size_t max_bytes) {
  max_bytes = std::max<size_t>(max_bytes, 32);
  // Escaping stops just past the limit, so a huge input costs only what is kept.
  const size_t budget = max_bytes - OmittedSuffix(s.size()).size();
  std::string out;
  size_t i = 0, cut_input = 0, cut_output = 0;
  while (i < s.size() && out.size() <= max_bytes) {
    i += AppendEscaped(s, i, false, out);
    if (out.size() <= budget) {
      cut_input = i;
      cut_output = out.size();
    }
  }
  if (i == s.size() && out.size() <= max_bytes) return out;
  out.resize(cut_output);
  return out + OmittedSuffix(s.size() - cut_input);
}

}  // namespace lanercnn::base
