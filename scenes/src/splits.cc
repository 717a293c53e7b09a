#include "lanercnn/scenes/splits.h"

#include <algorithm>
#include <fstream>
#include <set>
#include <sstream>

#include "absl/strings/str_format.h"
#include "builtin_splits.h"

namespace lanercnn::scenes {

std::string_view SplitName(Split s) {
  switch (s) {
    case Split::kTrain: return "train";
    case Split::kVal: return "val";
    case Split::kAll: return "all";
  }
  return "all";
}

absl::StatusOr<Split> ParseSplit(std::string_view name) {
  if (name == "train") return Split::kTrain;
  if (name == "val") return Split::kVal;
  if (name == "all") return Split::kAll;
  return absl::InvalidArgumentError(
      absl::StrFormat("unknown split '%s' (expected train, val or all)", name));
}

namespace {

// Text up to the second '_' ("CHN_SIND-893_451_T-526" -> "CHN_SIND-893").
std::string UpToSecondUnderscore(std::string_view id) {
  const size_t first = id.find('_');
  if (first == std::string_view::npos) return std::string(id);
  const size_t second = id.find('_', first + 1);
  return std::string(id.substr(0, second));
}

}  // namespace

SplitUnit SplitUnitOf(std::string_view source, std::string_view recording_id) {
  if (source != "interaction") {
    // Ids may carry a "<folder>/" prefix ("commonroad_sind/CHN_SIND-893_451_T-526").
    if (const size_t slash = recording_id.rfind('/'); slash != std::string_view::npos) {
      const SplitUnit inner = SplitUnitOf(source, recording_id.substr(slash + 1));
      return {inner.stratum, std::string(recording_id.substr(0, slash + 1)) + inner.unit};
    }
  }
  if (source == "interaction") {
    // "<location>/vehicle_tracks_NNN": one recording per file, balanced per location.
    const size_t slash = recording_id.find('/');
    return {std::string(recording_id.substr(0, slash)), std::string(recording_id)};
  }
  if (source == "sind" || source == "ngsim" || source == "exid") {
    // Windows "<country>_<recording>_<start>_T-<end>" cut from one recording stay together.
    return {std::string(source), UpToSecondUnderscore(recording_id)};
  }
  if (source == "highd") {
    // "DEU_LocationALower26-1_..." and "...Upper26-1..." are the two carriageways
    // of one highD recording: one unit.
    std::string unit = UpToSecondUnderscore(recording_id);
    for (const char* side : {"Lower", "Upper"}) {
      if (const size_t at = unit.find(side); at != std::string::npos) unit.erase(at, 5);
    }
    return {std::string(source), unit};
  }
  return {std::string(source), std::string(recording_id)};
}

std::map<std::string, Split> AssignSplits(std::string_view source,
                                          const std::vector<std::string>& recording_ids) {
  std::map<std::string, std::set<std::string>> units_by_stratum;
  for (const std::string& id : recording_ids) {
    const SplitUnit u = SplitUnitOf(source, id);
    units_by_stratum[u.stratum].insert(u.unit);
  }
  std::map<std::string, Split> unit_split;
  for (const auto& [stratum, units] : units_by_stratum) {
    size_t i = 0;
    for (const std::string& unit : units) {
      const bool val = units.size() == 1 || i % 5 == 2;
      unit_split[stratum + "\n" + unit] = val ? Split::kVal : Split::kTrain;
      ++i;
    }
  }
  std::map<std::string, Split> out;
  for (const std::string& id : recording_ids) {
    const SplitUnit u = SplitUnitOf(source, id);
    out[id] = unit_split[u.stratum + "\n" + u.unit];
  }
  return out;
}

std::string MakeSplitFile(std::string_view source, const std::map<std::string, Split>& assignment) {
  size_t val = 0;
  for (const auto& [id, s] : assignment) val += s == Split::kVal;
  std::ostringstream out;
  out << "# Train/val split of source '" << source << "' by whole recording (docs/scenes.md).\n"
      << "# " << assignment.size() << " recordings: " << assignment.size() - val << " train, "
      << val << " val. Written once by `lanercnn-eval write-splits`; do not regenerate.\n";
  for (const auto& [id, s] : assignment) out << SplitName(s) << " " << id << "\n";
  return out.str();
}

absl::Status SplitTable::AddFile(std::string_view source, std::string_view text,
                                 std::string_view file_label) {
  int line_number = 0;
  for (std::string_view rest = text; !rest.empty();) {
    const size_t end = rest.find('\n');
    std::string_view line = rest.substr(0, end);
    rest = end == std::string_view::npos ? std::string_view() : rest.substr(end + 1);
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line.empty() || line[0] == '#') continue;
    const size_t space = line.find(' ');
    if (space == std::string_view::npos || space + 1 >= line.size()) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s:%d: expected '<train|val> <recording id>'", file_label, line_number));
    }
    auto split = ParseSplit(line.substr(0, space));
    if (!split.ok() || *split == Split::kAll) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s:%d: split must be train or val, got '%s'", file_label, line_number,
          line.substr(0, space)));
    }
    auto [it, inserted] = splits_.emplace(
        std::make_pair(std::string(source), std::string(line.substr(space + 1))), *split);
    if (!inserted) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s:%d: recording '%s' is listed twice", file_label, line_number, it->first.second));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<SplitTable> SplitTable::Load(const std::filesystem::path& dir) {
  SplitTable table;
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) {
    return absl::NotFoundError(absl::StrFormat("splits folder %s does not exist", dir.string()));
  }
  std::vector<std::filesystem::path> files;
  for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
    if (entry.path().extension() == ".txt") files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  for (const auto& file : files) {
    std::ifstream in(file, std::ios::binary);
    std::stringstream text;
    text << in.rdbuf();
    if (absl::Status s = table.AddFile(file.stem().string(), text.str(), file.string()); !s.ok()) {
      return s;
    }
  }
  return table;
}

SplitTable SplitTable::Builtin() {
  SplitTable table;
  for (const internal::BuiltinSplitFile& f : internal::BuiltinSplitFiles()) {
    // The committed files are checked by the tests; a bad one fails them.
    (void)table.AddFile(f.source, f.text, absl::StrFormat("scenes/splits/%s.txt", f.source));
  }
  return table;
}

absl::StatusOr<SplitTable> SplitTable::LoadOrBuiltin(const std::filesystem::path& dir) {
  if (dir.empty()) return Builtin();
  return Load(dir);
}

std::optional<Split> SplitTable::Of(std::string_view source, std::string_view recording_id) const {
  auto it = splits_.find(std::make_pair(std::string(source), std::string(recording_id)));
  if (it == splits_.end()) return std::nullopt;
  return it->second;
}

bool SplitTable::In(Split split, std::string_view source, std::string_view recording_id) const {
  if (split == Split::kAll) return true;
  const auto s = Of(source, recording_id);
  return s.has_value() && *s == split;
}


}  // namespace lanercnn::scenes
