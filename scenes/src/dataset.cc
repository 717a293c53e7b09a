// Enumerating the recordings of a shared/data-like folder and loading them
// through the readers (see dataset.h for the layout).
#include "lanercnn/scenes/dataset.h"

#include <algorithm>
#include <system_error>

#include "absl/strings/str_format.h"
#include "csv_util.h"
#include "lanercnn/mapdb/file_io.h"

namespace lanercnn::scenes {
namespace fs = std::filesystem;

namespace {

bool EndsWith(const fs::path& p, std::string_view suffix) {
  return p.filename().string().ends_with(suffix);
}

// Entries of `dir` that pass `keep`, sorted by name. A missing folder is
// empty; other filesystem errors are returned (never thrown).
template <typename Keep>
absl::StatusOr<std::vector<fs::path>> Entries(const fs::path& dir, Keep keep) {
  std::vector<fs::path> out;
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return out;
  fs::directory_iterator it(dir, ec);
  for (; !ec && it != fs::directory_iterator(); it.increment(ec)) {
    if (keep(it->path())) out.push_back(it->path());
  }
  if (ec) {
    return absl::UnavailableError(
        absl::StrFormat("cannot list %s: %s", dir.string(), ec.message()));
  }
  std::sort(out.begin(), out.end());
  return out;
}

bool IsFile(const fs::path& p) {
  std::error_code ec;
  return fs::is_regular_file(p, ec);
}

bool IsDir(const fs::path& p) {
  std::error_code ec;
  return fs::is_directory(p, ec);
}

// `base` or `base.gz`, whichever exists (empty when neither does).
fs::path ExistingFile(const fs::path& base) {
  if (IsFile(base)) return base;
  fs::path gz = base;
  gz += ".gz";
  if (IsFile(gz)) return gz;
  return {};
}

// The first log_map_archive_*.json of `dir` or its map/ subfolder.
absl::StatusOr<fs::path> Av2Map(const fs::path& dir) {
  for (const fs::path& d : {dir, dir / "map"}) {
    absl::StatusOr<std::vector<fs::path>> maps = Entries(d, [](const fs::path& p) {
      const std::string name = p.filename().string();
      return name.starts_with("log_map_archive_") &&
             (name.ends_with(".json") || name.ends_with(".json.gz")) && IsFile(p);
    });
    if (!maps.ok()) return maps.status();
    if (!maps->empty()) return maps->front();
  }
  return fs::path();
}

// The CITY_NAME of an AV1 file's first data row ("" when there is none).
absl::StatusOr<std::string> Av1City(const fs::path& path) {
  absl::StatusOr<std::string> bytes = mapdb::ReadFile(path.string());
  if (!bytes.ok()) return bytes.status();
  csv::LineReader lines(*bytes);
  std::string_view line;
  std::optional<csv::Header> header;
  std::optional<int> column;
  csv::Splitter splitter;
  while (lines.Next(line)) {
    if (csv::IsBlank(line)) continue;
    if (!header.has_value()) {
      absl::StatusOr<csv::Header> h = csv::Header::Parse(line, path.string());
      if (!h.ok()) return std::string();
      header = *std::move(h);
      column = header->Find("CITY_NAME");
      if (!column.has_value()) return std::string();
      continue;
    }
    const std::vector<std::string_view>& f = splitter.Split(line);
    if (static_cast<int>(f.size()) == header->size() && !f[*column].empty()) {
      return std::string(f[*column]);
    }
  }
  return std::string();
}

std::string SceneSource(Source source) {
  switch (source) {
    case Source::kCommonRoadSind:
    case Source::kCommonRoadNgsim:
    case Source::kCommonRoadHighd:
    case Source::kCommonRoadExid:
      return absl::StrFormat("commonroad_%s", SourceName(source));
    default:
      return std::string(SourceName(source));
  }
}

Recording Make(Source source, std::string recording_id, fs::path path, fs::path map_path) {
  Recording r;
  r.source = source;
  r.recording_id = std::move(recording_id);
  r.path = std::move(path);
  r.map_path = std::move(map_path);
  if (!r.map_path.empty()) r.map_id = mapdb::FileStem(r.map_path.string());
  return r;
}

absl::Status ListInteraction(const fs::path& data, std::vector<Recording>& out) {
  absl::StatusOr<std::vector<fs::path>> locations =
      Entries(data / "interaction" / "recorded_trackfiles", IsDir);
  if (!locations.ok()) return locations.status();
  for (const fs::path& location : *locations) {
    const std::string name = location.filename().string();
    absl::StatusOr<std::vector<fs::path>> files = Entries(location, [](const fs::path& p) {
      return (EndsWith(p, ".csv") || EndsWith(p, ".csv.gz")) && IsFile(p);
    });
    if (!files.ok()) return files.status();
    const fs::path map = ExistingFile(data / "interaction" / "maps" / (name + ".osm"));
    for (const fs::path& f : *files) {
      Recording r = Make(Source::kInteraction, name + "/" + mapdb::FileStem(f.string()), f, map);
      // The reader's map id for this location, map file or not.
      r.map_id = name;
      out.push_back(std::move(r));
    }
  }
  return absl::OkStatus();
}

absl::Status ListCommonRoad(const fs::path& data, Source source, std::vector<Recording>& out) {
  const std::string folder = SceneSource(source);
  absl::StatusOr<std::vector<fs::path>> files = Entries(data / folder, [](const fs::path& p) {
    return (EndsWith(p, ".xml") || EndsWith(p, ".xml.gz")) && IsFile(p);
  });
  if (!files.ok()) return files.status();
  for (const fs::path& f : *files) {
    // The CommonRoad reader names a scene by its file stem (the benchmark
    // id), which is also its map id: each scenario file is its own map.
    out.push_back(Make(source, mapdb::FileStem(f.string()), f, f));
  }
  return absl::OkStatus();
}

absl::Status ListArgoverse1(const fs::path& data, std::vector<Recording>& out) {
  absl::StatusOr<std::vector<fs::path>> files =
      Entries(data / "argoverse1" / "forecasting", [](const fs::path& p) {
        return (EndsWith(p, ".csv") || EndsWith(p, ".csv.gz")) && IsFile(p);
      });
  if (!files.ok()) return files.status();
  for (const fs::path& f : *files) {
    absl::StatusOr<std::string> city = Av1City(f);
    if (!city.ok()) return city.status();
    fs::path map;
    if (!city->empty()) {
      map = ExistingFile(data / "argoverse1" / "map_centerlines" / (*city + "_lane_centerlines.csv"));
    }
    Recording r = Make(Source::kArgoverse1, "argoverse1/" + mapdb::FileStem(f.string()), f, map);
    if (!city->empty()) r.map_id = *city + "_lane_centerlines";
    out.push_back(std::move(r));
  }
  return absl::OkStatus();
}

absl::Status ListArgoverse2Scenarios(const fs::path& data, std::vector<Recording>& out) {
  absl::StatusOr<std::vector<fs::path>> folders =
      Entries(data / "argoverse2" / "forecasting", IsDir);
  if (!folders.ok()) return folders.status();
  for (const fs::path& folder : *folders) {
    absl::StatusOr<std::vector<fs::path>> files = Entries(folder, [](const fs::path& p) {
      return p.filename().string().starts_with("scenario_") &&
             (EndsWith(p, ".csv") || EndsWith(p, ".csv.gz")) && IsFile(p);
    });
    if (!files.ok()) return files.status();
    absl::StatusOr<fs::path> map = Av2Map(folder);
    if (!map.ok()) return map.status();
    for (const fs::path& f : *files) {
      std::string stem = mapdb::FileStem(f.string());
      stem.erase(0, std::string_view("scenario_").size());
      out.push_back(Make(Source::kArgoverse2Scenario, "argoverse2/" + stem, f, *map));
    }
  }
  return absl::OkStatus();
}

absl::Status ListArgoverse2SensorLogs(const fs::path& data, std::vector<Recording>& out) {
  absl::StatusOr<std::vector<fs::path>> logs = Entries(data / "argoverse2" / "sensor_logs", IsDir);
  if (!logs.ok()) return logs.status();
  for (const fs::path& log : *logs) {
    const fs::path tracks = ExistingFile(log / "tracks_city_DERIVED.csv");
    if (tracks.empty()) continue;
    absl::StatusOr<fs::path> map = Av2Map(log);
    if (!map.ok()) return map.status();
    out.push_back(Make(Source::kArgoverse2SensorLog,
                       "argoverse2_sensor/" + log.filename().string(), tracks, *map));
  }
  return absl::OkStatus();
}

}  // namespace

std::string_view SourceName(Source source) {
  switch (source) {
    case Source::kInteraction: return "interaction";
    case Source::kCommonRoadSind: return "sind";
    case Source::kCommonRoadNgsim: return "ngsim";
    case Source::kCommonRoadHighd: return "highd";
    case Source::kCommonRoadExid: return "exid";
    case Source::kArgoverse1: return "argoverse1";
    case Source::kArgoverse2Scenario: return "argoverse2";
    case Source::kArgoverse2SensorLog: return "argoverse2_sensor";
  }
  return "unknown";
}

absl::StatusOr<Source> ParseSource(std::string_view name) {
  std::string names;
  for (Source s : kAllSources) {
    if (SourceName(s) == name) return s;
    absl::StrAppendFormat(&names, "%s%s", names.empty() ? "" : ", ", SourceName(s));
  }
  return absl::InvalidArgumentError(
      absl::StrFormat("unknown source '%s' (known: %s)", name, names));
}

absl::StatusOr<std::vector<Recording>> ListRecordings(const fs::path& data_dir, Source source) {
  if (!IsDir(data_dir)) {
    return absl::NotFoundError(absl::StrFormat("data folder %s does not exist", data_dir.string()));
  }
  std::vector<Recording> out;
  absl::Status st;
  switch (source) {
    case Source::kInteraction: st = ListInteraction(data_dir, out); break;
    case Source::kCommonRoadSind:
    case Source::kCommonRoadNgsim:
    case Source::kCommonRoadHighd:
    case Source::kCommonRoadExid: st = ListCommonRoad(data_dir, source, out); break;
    case Source::kArgoverse1: st = ListArgoverse1(data_dir, out); break;
    case Source::kArgoverse2Scenario: st = ListArgoverse2Scenarios(data_dir, out); break;
    case Source::kArgoverse2SensorLog: st = ListArgoverse2SensorLogs(data_dir, out); break;
  }
  if (!st.ok()) return st;
  std::stable_sort(out.begin(), out.end(), [](const Recording& a, const Recording& b) {
    return a.recording_id < b.recording_id;
  });
  return out;
}

absl::StatusOr<ReadResult> LoadRecording(const Recording& recording) {
  const std::string name = recording.path.string();
  absl::StatusOr<std::string> bytes = mapdb::ReadFile(name);
  if (!bytes.ok()) return bytes.status();
  switch (recording.source) {
    case Source::kInteraction: return ReadInteractionTracks(*bytes, name, recording.map_id);
    case Source::kCommonRoadSind:
    case Source::kCommonRoadNgsim:
    case Source::kCommonRoadHighd:
    case Source::kCommonRoadExid:
      return ReadCommonRoadScenario(*bytes, name, SceneSource(recording.source));
    case Source::kArgoverse1: return ReadArgoverse1Csv(*bytes, name);
    case Source::kArgoverse2Scenario:
      return ReadArgoverse2ScenarioCsv(*bytes, name, recording.map_id);
    case Source::kArgoverse2SensorLog:
      return ReadArgoverse2SensorTracksCsv(*bytes, name, recording.map_id);
  }
  return absl::InvalidArgumentError(absl::StrFormat("%s: unknown source", name));
}

}  // namespace lanercnn::scenes
