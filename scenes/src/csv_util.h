// Private CSV helpers shared by the track readers (INTERACTION, Argoverse 1/2):
// line iteration with line numbers, field splitting, header lookup by name and
// allocation-free number parsing. The track files run to millions of fields,
// so nothing here goes through iostreams.
#ifndef LANERCNN_SCENES_CSV_UTIL_H_
#define LANERCNN_SCENES_CSV_UTIL_H_

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "absl/status/statusor.h"
#include "lanercnn/scenes/scene.h"

namespace lanercnn::scenes::csv {

// Iterates the lines of a text, without the "\n" or "\r\n" terminator.
class LineReader {
 public:
  explicit LineReader(std::string_view text) : text_(text) {}
  // False at the end of the text. A final line without "\n" is still a line.
  bool Next(std::string_view& line);
  // 1-based number of the line Next returned last.
  int line_number() const { return line_; }

 private:
  std::string_view text_;
  size_t pos_ = 0;
  int line_ = 0;
};

// Splits a line at commas. Fields are trimmed of spaces and tabs; a field in
// double quotes may hold commas and "" (an escaped quote). The views stay
// valid until the next Split.
class Splitter {
 public:
  const std::vector<std::string_view>& Split(std::string_view line);

 private:
  std::vector<std::string_view> fields_;
  std::vector<std::string> unquoted_;
};

std::string_view Trim(std::string_view s);
bool IsBlank(std::string_view line);

// The whole field must be a number; "nan"/"inf" (any case) are numbers, so a
// NaN coordinate reaches NormaliseScene, which counts it. A leading '+' is
// accepted. Empty fields are not numbers.
bool ParseDouble(std::string_view s, double& out);
bool ParseInt64(std::string_view s, int64_t& out);

// A header line: column names to indices.
class Header {
 public:
  // Fails on an empty header or a repeated column name. A UTF-8 byte-order
  // mark before the first name is ignored.
  static absl::StatusOr<Header> Parse(std::string_view line, std::string_view file_name);

  std::optional<int> Find(std::string_view name) const;
  // InvalidArgument "<file>: missing column '<name>' (header: a,b,c)".
  absl::StatusOr<int> Require(std::string_view name) const;
  int size() const { return static_cast<int>(names_.size()); }
  const std::string& Name(int i) const { return names_[static_cast<size_t>(i)]; }

 private:
  std::string file_name_;
  std::vector<std::string> names_;
};

// Actors of a scene by id, in order of first appearance. Track files group
// rows by actor, so the last actor is remembered to skip the hash lookup.
class ActorTable {
 public:
  explicit ActorTable(Scene& scene) : scene_(scene) {}
  // The actor with this id; a new one (only `id` set) is appended on first
  // sight, and `created` says so.
  Actor& Get(std::string_view id, bool& created);

 private:
  Scene& scene_;
  std::unordered_map<std::string, size_t> index_;
  std::string last_id_;
  size_t last_ = 0;
  bool has_last_ = false;
};

// "<file>:<line>", the prefix of every row-level example.
std::string Where(std::string_view file_name, int line);

// A field quoted for an example message, cut to a readable length.
std::string Quote(std::string_view field);

}  // namespace lanercnn::scenes::csv

#endif  // LANERCNN_SCENES_CSV_UTIL_H_
