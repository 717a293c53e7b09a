// CSV helpers for the track readers (see csv_util.h).
#include "csv_util.h"

#include <charconv>
#include <system_error>

#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"

namespace lanercnn::scenes::csv {

bool LineReader::Next(std::string_view& line) {
  if (pos_ >= text_.size()) return false;
  const size_t end = text_.find('\n', pos_);
  const size_t stop = end == std::string_view::npos ? text_.size() : end;
  line = text_.substr(pos_, stop - pos_);
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  pos_ = end == std::string_view::npos ? text_.size() : end + 1;
  ++line_;
  return true;
}

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

bool IsBlank(std::string_view line) { return Trim(line).empty(); }

const std::vector<std::string_view>& Splitter::Split(std::string_view line) {
  fields_.clear();
  if (line.find('"') == std::string_view::npos) {
    // The common case: no quoting, fields are views into the line.
    size_t start = 0;
    while (true) {
      const size_t comma = line.find(',', start);
      if (comma == std::string_view::npos) {
        fields_.push_back(Trim(line.substr(start)));
        break;
      }
      fields_.push_back(Trim(line.substr(start, comma - start)));
      start = comma + 1;
    }
    return fields_;
  }
  // Quoted fields are copied out unescaped; views are taken once all copies
  // exist so that no reallocation can move them.
  unquoted_.clear();
  std::string current;
  bool in_quotes = false;
  bool was_quoted = false;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (in_quotes) {
      if (c == '"') {
        if (i + 1 < line.size() && line[i + 1] == '"') {
          current.push_back('"');
          ++i;
        } else {
          in_quotes = false;
        }
      } else {
        current.push_back(c);
      }
    } else if (c == '"' && Trim(current).empty()) {
      current.clear();
      in_quotes = true;
      was_quoted = true;
    } else if (c == ',') {
      unquoted_.push_back(was_quoted ? current : std::string(Trim(current)));
      current.clear();
      was_quoted = false;
    } else if (!(was_quoted && (c == ' ' || c == '\t'))) {
      current.push_back(c);
    }
  }
  unquoted_.push_back(was_quoted ? current : std::string(Trim(current)));
  for (const std::string& f : unquoted_) fields_.push_back(f);
  return fields_;
}

bool ParseDouble(std::string_view s, double& out) {
  // from_chars takes no '+'; one is allowed, but not "+-1".
  if (!s.empty() && s.front() == '+') {
    s.remove_prefix(1);
    if (!s.empty() && s.front() == '-') return false;
  }
  if (s.empty()) return false;
  const char* end = s.data() + s.size();
  const auto [ptr, ec] = std::from_chars(s.data(), end, out);
  // Out-of-range values (1e999) come back as errc::result_out_of_range;
  // they are not numbers we can use, so the row counts as malformed.
  return ec == std::errc() && ptr == end;
}

bool ParseInt64(std::string_view s, int64_t& out) {
  if (!s.empty() && s.front() == '+') {
    s.remove_prefix(1);
    if (!s.empty() && s.front() == '-') return false;
  }
  if (s.empty()) return false;
  const char* end = s.data() + s.size();
  const auto [ptr, ec] = std::from_chars(s.data(), end, out);
  return ec == std::errc() && ptr == end;
}

absl::StatusOr<Header> Header::Parse(std::string_view line, std::string_view file_name) {
  if (line.starts_with("\xEF\xBB\xBF")) line.remove_prefix(3);
  Header header;
  header.file_name_ = std::string(file_name);
  if (IsBlank(line)) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: empty header line", file_name));
  }
  Splitter splitter;
  for (std::string_view name : splitter.Split(line)) {
    if (header.Find(name).has_value()) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s:1: column '%s' appears twice in the header", file_name, name));
    }
    header.names_.emplace_back(name);
  }
  return header;
}

std::optional<int> Header::Find(std::string_view name) const {
  for (size_t i = 0; i < names_.size(); ++i) {
    if (names_[i] == name) return static_cast<int>(i);
  }
  return std::nullopt;
}

absl::StatusOr<int> Header::Require(std::string_view name) const {
  if (std::optional<int> i = Find(name)) return *i;
  return absl::InvalidArgumentError(absl::StrFormat("%s: missing column '%s' (header: %s)",
                                                    file_name_, name, absl::StrJoin(names_, ",")));
}

Actor& ActorTable::Get(std::string_view id, bool& created) {
  created = false;
  if (has_last_ && id == last_id_) return scene_.actors[last_];
  last_id_.assign(id);
  auto [it, inserted] = index_.try_emplace(last_id_, scene_.actors.size());
  if (inserted) {
    created = true;
    scene_.actors.emplace_back();
    scene_.actors.back().id = last_id_;
  }
  last_ = it->second;
  has_last_ = true;
  return scene_.actors[last_];
}

std::string Where(std::string_view file_name, int line) {
  return absl::StrFormat("%s:%d", file_name, line);
}

std::string Quote(std::string_view field) {
  constexpr size_t kMax = 40;
  if (field.size() > kMax) return absl::StrFormat("'%s...'", field.substr(0, kMax));
  return absl::StrFormat("'%s'", field);
}

}  // namespace lanercnn::scenes::csv
