// lanercnn-map: ingest, inspect, query, export and validate maps in a store.
//
//   lanercnn-map ingest   --db maps.db [--map-id ID] [--format F] [--origin LAT,LON[,ALT]]
//                         [--projector P] [--mgrs-grid G] [--projector-info YAML] FILE...
//                         [--keep-versions N]
//   lanercnn-map list     --db maps.db [--json]
//   lanercnn-map versions --db maps.db MAP_ID [--json]     (held versions, newest first)
//   lanercnn-map info     --db maps.db MAP_ID [--version N] [--json]
//   lanercnn-map query    --db maps.db MAP_ID [--version N] (--bbox X0,Y0,X1,Y1 | --point X,Y
//                         [--radius R])
//   lanercnn-map export   --db maps.db MAP_ID [--version N] [-o FILE] [--local] [--boundaries]
//   lanercnn-map validate --db maps.db [--version N] [MAP_ID...]
//                         (no id: every held version of every map + store integrity)
//   lanercnn-map delete   --db maps.db MAP_ID [--version N]   (no version: every version)
//
// --version N reads that held version; without it a command reads the latest.
//
// Exit codes: 0 success, 1 a command failed (the message names the file and
// element), 2 bad command line.
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "absl/strings/str_format.h"
#include "lanercnn/base/text.h"
#include "lanercnn/mapdb/file_io.h"
#include "lanercnn/mapdb/geojson.h"
#include "lanercnn/mapdb/importer.h"
#include "lanercnn/mapdb/map_store.h"
#include "lanercnn/mapdb/projector_info.h"

namespace lanercnn::mapdb {
namespace {

int Fail(const absl::Status& status) {
  // Messages quote input files: their control bytes are shown, not sent to the terminal.
  std::cerr << "lanercnn-map: error: " << base::EscapeControl(std::string(status.message())) << "\n";
  return 1;
}

nlohmann::json InfoToJson(const MapInfo& m) {
  return {{"map_id", m.map_id},
          {"version", m.version},
          {"format", MapFormatName(m.format)},
          {"source_name", m.source_name},
          {"source_sha256", m.source_sha256},
          {"frame",
           {{"kind", m.frame.kind},
            {"utm_zone", m.frame.utm_zone},
            {"utm_north", m.frame.utm_north},
            {"mgrs_grid", m.frame.mgrs_grid},
            {"origin_lat", m.frame.origin_lat ? nlohmann::json(*m.frame.origin_lat) : nlohmann::json()},
            {"origin_lon", m.frame.origin_lon ? nlohmann::json(*m.frame.origin_lon) : nlohmann::json()},
            {"origin_alt", m.frame.origin_alt ? nlohmann::json(*m.frame.origin_alt) : nlohmann::json()},
            {"vertical_datum", m.frame.vertical_datum},
            {"origin_x", m.frame.origin_x},
            {"origin_y", m.frame.origin_y},
            {"proj_definition", m.frame.proj_definition},
            {"description", m.frame.description}}},
          {"bbox", {m.bbox.min_x, m.bbox.min_y, m.bbox.max_x, m.bbox.max_y}},
          {"lanes", m.lane_count},
          {"segments", m.segment_count},
          {"relations", m.relation_count},
          {"inferred_relations", m.inferred_relation_count},
          {"warnings", m.warnings},
          {"ingested_at", m.ingested_at},
          {"ingest_seconds", m.ingest_seconds}};
}

absl::StatusOr<std::unique_ptr<MapStore>> OpenStore(const std::string& db, bool read_only) {
  MapStore::Options options;
  options.read_only = read_only;
  options.create_if_missing = !read_only;
  return MapStore::Open(db, options);
}

// A one-line progress display: rewritten in place on a terminal, else one
// line per stage.
class Progress {
 public:
  explicit Progress(std::string file) : file_(std::move(file)), tty_(isatty(STDERR_FILENO)) {}
  void operator()(std::string_view stage, double fraction) {
    if (tty_) {
      std::fprintf(stderr, "\r%s: %-18.*s %3.0f%%", file_.c_str(), static_cast<int>(stage.size()),
                   stage.data(), 100 * fraction);
      if (fraction >= 1.0) std::fputc('\n', stderr);
    } else if (stage != last_) {
      std::fprintf(stderr, "%s: %.*s\n", file_.c_str(), static_cast<int>(stage.size()),
                   stage.data());
    }
    last_ = std::string(stage);
  }

 private:
  std::string file_;
  bool tty_;
  std::string last_;
};

struct IngestArgs {
  std::string map_id;
  std::string format = "auto";
  std::string origin;
  std::string projector;       // Empty: map_projector_info.yaml beside the file, else utm.
  std::string mgrs_grid;
  std::string projector_info;  // An explicit map_projector_info.yaml.
  std::vector<std::string> files;
  bool verbose = false;
  bool seal = false;  // Leave the store in one file, ready to publish.
  int keep_versions = 0;  // Versions of each id to hold; 0: the store's default.
};

// --version N (0: not given, the latest).
std::optional<int64_t> VersionArg(int64_t version) {
  return version > 0 ? std::optional<int64_t>(version) : std::nullopt;
}

std::string VersionList(const std::vector<int64_t>& versions) {
  std::string out;
  for (int64_t v : versions) out += absl::StrFormat("%sv%d", out.empty() ? "" : ", ", v);
  return out;
}

// Ingests args.files into `db` (1: a file failed, 2: bad arguments).
int IngestFiles(const std::string& db, const IngestArgs& args) {
  if (!args.map_id.empty() && args.files.size() != 1) {
    std::cerr << "lanercnn-map: error: --map-id needs exactly one FILE\n";
    return 2;
  }
  auto format = ParseMapFormat(args.format);
  if (!format.ok()) return Fail(format.status());
  ImportOptions options;
  if (!args.origin.empty()) {
    double lat = 0, lon = 0, alt = 0;
    char extra = 0;
    const int n = std::sscanf(args.origin.c_str(), "%lf,%lf,%lf%c", &lat, &lon, &alt, &extra);
    if (n != 2 && n != 3) {
      std::cerr << "lanercnn-map: error: --origin wants LAT,LON or LAT,LON,ALT, got '"
                << args.origin << "'\n";
      return 2;
    }
    options.origin_lat = lat;
    options.origin_lon = lon;
    if (n == 3) options.origin_alt = alt;
  }
  if (!args.projector.empty()) {
    auto projector = ParseProjector(args.projector, "--projector");
    if (!projector.ok()) {
      std::cerr << "lanercnn-map: error: " << projector.status().message() << "\n";
      return 2;
    }
    options.projector = *projector;
  }
  options.mgrs_grid = args.mgrs_grid;
  if (!args.mgrs_grid.empty()) {
    if (args.projector.empty()) options.projector = Projector::kMgrs;
    if (options.projector != Projector::kMgrs) {
      std::cerr << "lanercnn-map: error: --mgrs-grid needs --projector mgrs\n";
      return 2;
    }
  }
  const bool explicit_projector = !args.projector.empty() || !args.mgrs_grid.empty();
  if (!args.projector_info.empty()) {
    if (explicit_projector || !args.origin.empty()) {
      std::cerr << "lanercnn-map: error: --projector-info excludes --projector, --mgrs-grid and "
                   "--origin\n";
      return 2;
    }
    auto yaml = ReadFile(args.projector_info);
    if (!yaml.ok()) return Fail(yaml.status());
    if (auto s = ApplyMapProjectorInfo(*yaml, args.projector_info, options); !s.ok()) return Fail(s);
  }
  if (std::filesystem::is_symlink(db)) {
    std::cerr << "lanercnn-map: error: " << db
              << " is a link to a published snapshot, which is never written; use "
                 "`lanercnn-map publish --root DIR` to publish a new release\n";
    return 2;
  }
  auto store = OpenStore(db, false);
  if (!store.ok()) return Fail(store.status());
  int failures = 0;
  for (const std::string& file : args.files) {
    const auto start = std::chrono::steady_clock::now();
    auto bytes = ReadFile(file);
    if (!bytes.ok()) { ++failures; Fail(bytes.status()); continue; }
    // Autoware keeps the projector in map_projector_info.yaml beside the map;
    // flags on the command line win over it.
    ImportOptions file_options = options;
    const MapFormat file_format =
        *format != MapFormat::kUnspecified
            ? *format
            : DetectMapFormat(file, *bytes).value_or(MapFormat::kUnspecified);
    if (file_format == MapFormat::kLanelet2Osm && args.projector_info.empty() &&
        !explicit_projector && args.origin.empty()) {
      const std::filesystem::path beside =
          std::filesystem::path(file).parent_path() / std::string(kMapProjectorInfoFileName);
      std::error_code ec;
      if (std::filesystem::is_regular_file(beside, ec)) {
        auto yaml = ReadFile(beside.string());
        if (!yaml.ok()) { ++failures; Fail(yaml.status()); continue; }
        if (auto s = ApplyMapProjectorInfo(*yaml, beside.string(), file_options); !s.ok()) {
          ++failures; Fail(s); continue;
        }
        std::fprintf(stderr, "%s: projector %s from %s\n", file.c_str(),
                     std::string(ProjectorName(file_options.projector)).c_str(),
                     beside.string().c_str());
      }
    }
    Progress progress(file);
    progress("parsing", 0.0);
    auto graph = ImportMap(*bytes, file, *format, file_options);
    if (!graph.ok()) { ++failures; Fail(graph.status()); continue; }
    IngestRequest request;
    request.map_id = args.map_id.empty() ? FileStem(file) : args.map_id;
    request.format = *format;
    if (request.format == MapFormat::kUnspecified) {
      request.format = DetectMapFormat(file, *bytes).value_or(MapFormat::kUnspecified);
    }
    request.source_name = file.substr(file.find_last_of('/') + 1);
    request.source_sha256 = Sha256Hex(*bytes);
    request.parse_seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    request.keep_versions = args.keep_versions;
    std::vector<int64_t> pruned;
    auto info = (*store)->Ingest(request, *graph, std::ref(progress), &pruned);
    if (!info.ok()) { ++failures; Fail(info.status()); continue; }
    std::printf(
        "ingested %s v%lld from %s (%s): %lld lanes, %lld segments, %lld relations (%lld "
        "inferred), %zu warnings, %.2f s\n",
        info->map_id.c_str(), static_cast<long long>(info->version), request.source_name.c_str(),
        std::string(MapFormatName(info->format)).c_str(), static_cast<long long>(info->lane_count),
        static_cast<long long>(info->segment_count), static_cast<long long>(info->relation_count),
        static_cast<long long>(info->inferred_relation_count), info->warnings.size(),
        info->ingest_seconds);
    if (!pruned.empty()) {
      std::printf("  pruned %s (keeping %d versions)\n", VersionList(pruned).c_str(),
                  args.keep_versions > 0 ? args.keep_versions : kDefaultKeepVersions);
    }
    const size_t shown = args.verbose ? info->warnings.size() : std::min<size_t>(3, info->warnings.size());
    for (size_t i = 0; i < shown; ++i) {
      std::printf("  warning: %s\n", base::EscapeControl(info->warnings[i]).c_str());
    }
    if (shown < info->warnings.size()) {
      std::printf("  ... %zu more warnings (--verbose shows all)\n", info->warnings.size() - shown);
    }
  }
  if (failures > 0 && args.files.size() > 1) {
    std::cerr << absl::StrFormat("lanercnn-map: %d of %d files failed\n", failures,
                                 args.files.size());
  }
  if (failures == 0 && args.seal) {
    if (absl::Status sealed = (*store)->Seal(); !sealed.ok()) return Fail(sealed);
  }
  return failures == 0 ? 0 : 1;
}

int RunIngest(const std::string& db, const IngestArgs& args) { return IngestFiles(db, args); }

// Publishes a new release of the store under `root`: root/current is a
// symbolic link to root/releases/maps-<sha256 prefix>.db. The release is
// made from a copy of the current one (or a new store), ingested, sealed,
// named by its content and only then linked, by an atomic rename of the
// link; a failure leaves root/current as it was. Releases are never written
// again, so readers holding an old one (servers opened on root/current
// before) keep a consistent store; the `keep` newest releases besides the
// current one stay on disk for them.
int RunPublish(const std::string& root, IngestArgs args, int keep) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::path dir(root), releases = dir / "releases", link = dir / "current";
  fs::create_directories(releases, ec);
  if (ec) {
    return Fail(absl::UnavailableError(
        absl::StrFormat("cannot create %s: %s", releases.string(), ec.message())));
  }
  const fs::path incoming = releases / absl::StrFormat(".incoming-%d.db", ::getpid());
  fs::remove(incoming, ec);
  if (fs::exists(link)) {
    const fs::path current = fs::canonical(link, ec);
    if (ec || !fs::copy_file(current, incoming, ec)) {
      return Fail(absl::UnavailableError(absl::StrFormat(
          "cannot copy the current release %s: %s", link.string(), ec.message())));
    }
  }
  args.seal = true;
  const int rc = IngestFiles(incoming.string(), args);
  if (rc != 0) {
    fs::remove(incoming, ec);
    std::cerr << "lanercnn-map: nothing published; " << link.string() << " is unchanged\n";
    return rc;
  }
  auto bytes = ReadFile(incoming.string());
  if (!bytes.ok()) return Fail(bytes.status());
  const std::string name = "maps-" + Sha256Hex(*bytes).substr(0, 16) + ".db";
  if (fs::exists(releases / name)) {
    fs::remove(incoming, ec);  // The same content is published already.
  } else {
    fs::rename(incoming, releases / name, ec);
    if (ec) return Fail(absl::UnavailableError(absl::StrFormat("rename: %s", ec.message())));
  }
  // The link is replaced atomically: readers see the old release or the new.
  const fs::path next_link = dir / absl::StrFormat(".current-%d", ::getpid());
  fs::remove(next_link, ec);
  fs::create_symlink(fs::path("releases") / name, next_link, ec);
  if (!ec) fs::rename(next_link, link, ec);
  if (ec) {
    fs::remove(next_link, ec);
    return Fail(absl::UnavailableError(absl::StrFormat("cannot re-point %s", link.string())));
  }
  if (const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY); fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
  // Old releases beyond `keep`, oldest first. Deleting one that a server
  // still holds is safe: it reads it through its open descriptor.
  std::vector<std::pair<fs::file_time_type, fs::path>> old;
  for (const auto& e : fs::directory_iterator(releases, ec)) {
    const std::string n = e.path().filename().string();
    if (n.rfind("maps-", 0) == 0 && n != name) old.emplace_back(e.last_write_time(ec), e.path());
  }
  std::sort(old.begin(), old.end());
  for (size_t i = 0; i + static_cast<size_t>(std::max(keep, 0)) < old.size(); ++i) {
    fs::remove(old[i].second, ec);
  }
  std::printf("published %s as %s\n", (releases / name).c_str(), link.c_str());
  return 0;
}

int RunList(const std::string& db, bool json) {
  auto store = OpenStore(db, true);
  if (!store.ok()) return Fail(store.status());
  auto maps = (*store)->ListMaps();
  if (!maps.ok()) return Fail(maps.status());
  if (json) {
    nlohmann::json out = nlohmann::json::array();
    for (const MapInfo& m : *maps) out.push_back(InfoToJson(m));
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  std::printf("%-40s %7s %-16s %8s %9s %9s\n", "MAP", "VERSION", "FORMAT", "LANES", "SEGMENTS",
              "RELATIONS");
  for (const MapInfo& m : *maps) {
    std::printf("%-40s %7lld %-16s %8lld %9lld %9lld\n", m.map_id.c_str(),
                static_cast<long long>(m.version), std::string(MapFormatName(m.format)).c_str(),
                static_cast<long long>(m.lane_count), static_cast<long long>(m.segment_count),
                static_cast<long long>(m.relation_count));
  }
  std::printf("%zu maps\n", maps->size());
  return 0;
}

int RunVersions(const std::string& db, const std::string& map_id, bool json) {
  auto store = OpenStore(db, true);
  if (!store.ok()) return Fail(store.status());
  auto versions = (*store)->ListMapVersions(map_id);
  if (!versions.ok()) return Fail(versions.status());
  if (json) {
    nlohmann::json out = nlohmann::json::array();
    for (const MapInfo& m : *versions) out.push_back(InfoToJson(m));
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  std::printf("%7s %-20s %-16s %8s %9s  %s\n", "VERSION", "INGESTED", "FORMAT", "LANES",
              "SEGMENTS", "SOURCE");
  for (const MapInfo& m : *versions) {
    std::printf("%7lld %-20s %-16s %8lld %9lld  %s (sha256 %.12s)\n",
                static_cast<long long>(m.version), m.ingested_at.c_str(),
                std::string(MapFormatName(m.format)).c_str(),
                static_cast<long long>(m.lane_count), static_cast<long long>(m.segment_count),
                m.source_name.c_str(), m.source_sha256.c_str());
  }
  std::printf("%zu versions of %s, newest first\n", versions->size(), map_id.c_str());
  return 0;
}

int RunInfo(const std::string& db, const std::string& map_id, int64_t version, bool json) {
  auto store = OpenStore(db, true);
  if (!store.ok()) return Fail(store.status());
  auto info = (*store)->GetMap(map_id, VersionArg(version));
  if (!info.ok()) return Fail(info.status());
  if (json) {
    std::cout << InfoToJson(*info).dump(2) << "\n";
    return 0;
  }
  const MapInfo& m = *info;
  std::printf("map        %s (version %lld)\n", m.map_id.c_str(), static_cast<long long>(m.version));
  std::printf("source     %s (%s, sha256 %s)\n", m.source_name.c_str(),
              std::string(MapFormatName(m.format)).c_str(), m.source_sha256.c_str());
  std::printf("frame      %s: %s\n", m.frame.kind.c_str(), m.frame.description.c_str());
  if (!m.frame.proj_definition.empty()) {
    std::printf("projection %s, origin (%.3f, %.3f)\n", m.frame.proj_definition.c_str(),
                m.frame.origin_x, m.frame.origin_y);
  }
  if (!m.frame.mgrs_grid.empty()) std::printf("mgrs grid  %s\n", m.frame.mgrs_grid.c_str());
  if (m.frame.origin_lat && m.frame.origin_lon) {
    std::printf("origin     lat %.9f, lon %.9f", *m.frame.origin_lat, *m.frame.origin_lon);
    if (m.frame.origin_alt) std::printf(", alt %.3f m", *m.frame.origin_alt);
    std::printf("\n");
  }
  if (!m.frame.vertical_datum.empty()) {
    std::printf("vertical   %s\n", m.frame.vertical_datum.c_str());
  }
  std::printf("bbox       [%.2f, %.2f] - [%.2f, %.2f] (%.0f x %.0f m)\n", m.bbox.min_x,
              m.bbox.min_y, m.bbox.max_x, m.bbox.max_y, m.bbox.max_x - m.bbox.min_x,
              m.bbox.max_y - m.bbox.min_y);
  std::printf("lanes      %lld\nsegments   %lld\nrelations  %lld (%lld inferred)\n",
              static_cast<long long>(m.lane_count), static_cast<long long>(m.segment_count),
              static_cast<long long>(m.relation_count),
              static_cast<long long>(m.inferred_relation_count));
  std::printf("ingested   %s in %.2f s\nwarnings   %zu\n", m.ingested_at.c_str(), m.ingest_seconds,
              m.warnings.size());
  for (const std::string& w : m.warnings) std::printf("  %s\n", base::EscapeControl(w).c_str());
  return 0;
}

bool ParseDoubles(const std::string& text, std::vector<double>& out, size_t n) {
  out.clear();
  size_t pos = 0;
  while (pos <= text.size() && out.size() < n + 1) {
    const size_t comma = text.find(',', pos);
    const std::string part = text.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    char* end = nullptr;
    const double v = std::strtod(part.c_str(), &end);
    if (part.empty() || end != part.c_str() + part.size()) return false;
    out.push_back(v);
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  return out.size() == n;
}

int RunQuery(const std::string& db, const std::string& map_id, int64_t version,
             const std::string& bbox, const std::string& point, double radius, bool json) {
  Box2 box;
  std::vector<double> v;
  if (!bbox.empty()) {
    if (!ParseDoubles(bbox, v, 4)) {
      std::cerr << "lanercnn-map: error: --bbox wants X0,Y0,X1,Y1, got '" << bbox << "'\n";
      return 2;
    }
    box = {v[0], v[1], v[2], v[3]};
  } else if (!point.empty()) {
    if (!ParseDoubles(point, v, 2)) {
      std::cerr << "lanercnn-map: error: --point wants X,Y, got '" << point << "'\n";
      return 2;
    }
    box = Box2::Around({v[0], v[1]}, radius);
  } else {
    std::cerr << "lanercnn-map: error: query needs --bbox or --point\n";
    return 2;
  }
  auto store = OpenStore(db, true);
  if (!store.ok()) return Fail(store.status());
  auto segments = (*store)->QuerySegments(map_id, box, VersionArg(version));
  if (!segments.ok()) return Fail(segments.status());
  if (json) {
    nlohmann::json out = nlohmann::json::array();
    for (const StoredSegment& s : *segments) {
      out.push_back({{"segment", s.map_index},
                     {"lane", s.lane_source_id},
                     {"index_in_lane", s.index_in_lane},
                     {"start", {s.start.x, s.start.y}},
                     {"end", {s.end.x, s.end.y}}});
    }
    std::cout << out.dump(2) << "\n";
    return 0;
  }
  std::printf("%8s %-20s %5s %22s %22s\n", "SEGMENT", "LANE", "INDEX", "START", "END");
  for (const StoredSegment& s : *segments) {
    std::printf("%8d %-20s %5d %10.2f,%11.2f %10.2f,%11.2f\n", s.map_index,
                s.lane_source_id.c_str(), s.index_in_lane, s.start.x, s.start.y, s.end.x,
                s.end.y);
  }
  std::printf("%zu segments\n", segments->size());
  return 0;
}

int RunExport(const std::string& db, const std::string& map_id, int64_t version,
              const std::string& output, const GeoJsonOptions& options) {
  auto store = OpenStore(db, true);
  if (!store.ok()) return Fail(store.status());
  auto info = (*store)->GetMap(map_id, VersionArg(version));
  if (!info.ok()) return Fail(info.status());
  auto graph = (*store)->LoadLaneGraph(map_id, info->version);
  if (!graph.ok()) return Fail(graph.status());
  auto text = LaneGraphToGeoJson(*info, *graph, options);
  if (!text.ok()) return Fail(text.status());
  if (output.empty() || output == "-") {
    std::cout << *text << "\n";
    return 0;
  }
  std::ofstream out(output, std::ios::binary);
  out << *text << "\n";
  if (!out) return Fail(absl::PermissionDeniedError(absl::StrFormat("%s: cannot write", output)));
  std::fprintf(stderr, "wrote %s (%s v%lld, %lld lanes)\n", output.c_str(), map_id.c_str(),
               static_cast<long long>(info->version), static_cast<long long>(info->lane_count));
  return 0;
}

int RunValidate(const std::string& db, const std::vector<std::string>& ids, int64_t version) {
  auto store = OpenStore(db, true);
  if (!store.ok()) return Fail(store.status());
  bool failed = false;
  // (map id, version to check): the given ids at --version (or their latest),
  // or, with no id, every held version of every map.
  std::vector<std::pair<std::string, std::optional<int64_t>>> targets;
  for (const std::string& id : ids) targets.emplace_back(id, VersionArg(version));
  if (ids.empty()) {
    auto integrity = (*store)->CheckIntegrity();
    if (!integrity.ok()) return Fail(integrity.status());
    for (const std::string& p : integrity->problems) std::printf("store: error: %s\n", p.c_str());
    failed |= !integrity->problems.empty();
    std::printf("store %s: %s\n", db.c_str(), integrity->problems.empty() ? "ok" : "CORRUPT");
    auto maps = (*store)->ListMaps();
    if (!maps.ok()) return Fail(maps.status());
    for (const MapInfo& m : *maps) {
      auto versions = (*store)->ListMapVersions(m.map_id);
      if (!versions.ok()) return Fail(versions.status());
      for (const MapInfo& v : *versions) targets.emplace_back(v.map_id, v.version);
    }
  }
  for (const auto& [map_id, map_version] : targets) {
    auto report = (*store)->ValidateMap(map_id, map_version);
    if (!report.ok()) { Fail(report.status()); failed = true; continue; }
    const char* id = map_id.c_str();
    const auto v = static_cast<long long>(report->map_version);
    for (const std::string& e : report->errors) std::printf("%s v%lld: error: %s\n", id, v, e.c_str());
    for (const std::string& w : report->warnings) {
      std::printf("%s v%lld: warning: %s\n", id, v, w.c_str());
    }
    std::printf(
        "%s: %s (v%lld): %lld connected parts, %lld isolated lanes, %lld lanes without successor, "
        "%lld without predecessor\n",
        id, report->errors.empty() ? "ok" : "INVALID", v,
        static_cast<long long>(report->connected_components),
        static_cast<long long>(report->isolated_lanes),
        static_cast<long long>(report->lanes_without_successor),
        static_cast<long long>(report->lanes_without_predecessor));
    failed |= !report->errors.empty();
  }
  return failed ? 1 : 0;
}

int RunDelete(const std::string& db, const std::string& map_id, int64_t version) {
  auto store = OpenStore(db, false);
  if (!store.ok()) return Fail(store.status());
  if (version > 0) {
    if (auto s = (*store)->DeleteMapVersion(map_id, version); !s.ok()) return Fail(s);
    std::printf("deleted %s v%lld\n", map_id.c_str(), static_cast<long long>(version));
    return 0;
  }
  if (auto s = (*store)->DeleteMap(map_id); !s.ok()) return Fail(s);
  std::printf("deleted %s (every version)\n", map_id.c_str());
  return 0;
}

}  // namespace
}  // namespace lanercnn::mapdb

int main(int argc, char** argv) {
  using namespace lanercnn::mapdb;
  CLI::App app{"lanercnn-map: the LaneRCNN map store (SQLite lane graphs with an R*Tree)"};
  app.require_subcommand(1);
  std::string db;
  bool json = false;

  IngestArgs ingest;
  auto* ingest_cmd = app.add_subcommand("ingest", "Import map files into the store (one transaction each)");
  ingest_cmd->add_option("--db", db, "Map store file (created if missing)")->required();
  ingest_cmd->add_option("--map-id", ingest.map_id, "Map id (default: the file name without extensions)");
  ingest_cmd->add_option("--format", ingest.format,
                         "auto, lanelet2_osm, commonroad_xml, argoverse2_json, argoverse1_csv or "
                         "opendrive")
      ->default_val("auto");
  ingest_cmd->add_option("--origin", ingest.origin,
                         "Lanelet2: geodetic origin LAT,LON[,ALT] of the local frame (ALT: "
                         "local_cartesian's height, m)");
  ingest_cmd->add_option("--projector", ingest.projector,
                         "Lanelet2: utm (default), mgrs, local_cartesian or transverse_mercator "
                         "(default: map_projector_info.yaml beside the file, else utm)");
  ingest_cmd->add_option("--mgrs-grid", ingest.mgrs_grid,
                         "Lanelet2, mgrs: the 100 km square, e.g. 54SUE");
  ingest_cmd->add_option("--projector-info", ingest.projector_info,
                         "Lanelet2: an Autoware map_projector_info.yaml to use");
  ingest_cmd->add_flag("-v,--verbose", ingest.verbose, "Print every warning");
  ingest_cmd->add_option("--keep-versions", ingest.keep_versions,
                         "Versions of each map id to hold, the new one included; older ones are "
                         "pruned in the ingest's transaction (default 3; 1: only the latest)")
      ->check(CLI::Range(1, 1000000));
  ingest_cmd->add_option("files", ingest.files,
                         "Map files (.osm, .xml, .json, .csv, .xodr; .gz accepted)")
      ->required();

  IngestArgs publish;
  std::string root;
  int keep = 3;
  auto* publish_cmd = app.add_subcommand(
      "publish", "Ingest map files into a new immutable release of a store and link it as current");
  publish_cmd->add_option("--root", root, "Folder holding current (a link) and releases/")
      ->required();
  publish_cmd->add_option("--format", publish.format,
                          "auto, lanelet2_osm, commonroad_xml, argoverse2_json, argoverse1_csv or "
                          "opendrive")
      ->default_val("auto");
  publish_cmd->add_option("--map-id", publish.map_id, "Map id (default: the file name without extensions)");
  publish_cmd->add_option("--origin", publish.origin,
                         "Lanelet2: geodetic origin LAT,LON[,ALT] of the local frame (ALT: "
                         "local_cartesian's height, m)");
  publish_cmd->add_option("--projector", publish.projector,
                         "Lanelet2: utm (default), mgrs, local_cartesian or transverse_mercator "
                         "(default: map_projector_info.yaml beside the file, else utm)");
  publish_cmd->add_option("--mgrs-grid", publish.mgrs_grid,
                         "Lanelet2, mgrs: the 100 km square, e.g. 54SUE");
  publish_cmd->add_option("--projector-info", publish.projector_info,
                         "Lanelet2: an Autoware map_projector_info.yaml to use");
  publish_cmd->add_option("--keep", keep, "Older releases to keep for servers still reading them")
      ->default_val(3);
  publish_cmd->add_option("--keep-versions", publish.keep_versions,
                          "Versions of each map id the release holds (default 3)")
      ->check(CLI::Range(1, 1000000));
  publish_cmd->add_option("files", publish.files,
                          "Map files (.osm, .xml, .json, .csv, .xodr; .gz accepted)")
      ->required();

  auto* list_cmd = app.add_subcommand("list", "List the maps in the store");
  list_cmd->add_option("--db", db, "Map store file")->required();
  list_cmd->add_flag("--json", json, "Print JSON");

  std::string map_id;
  int64_t version = 0;
  auto add_version = [&version](CLI::App* cmd, const char* what) {
    cmd->add_option("--version", version, what)->check(CLI::Range(int64_t{1}, INT64_MAX));
  };
  auto* versions_cmd =
      app.add_subcommand("versions", "List the held versions of one map, newest first");
  versions_cmd->add_option("--db", db, "Map store file")->required();
  versions_cmd->add_option("map_id", map_id, "Map id")->required();
  versions_cmd->add_flag("--json", json, "Print JSON");

  auto* info_cmd = app.add_subcommand("info", "Show one map's statistics, frame and warnings");
  info_cmd->add_option("--db", db, "Map store file")->required();
  info_cmd->add_option("map_id", map_id, "Map id")->required();
  add_version(info_cmd, "Held version to show (default: the latest)");
  info_cmd->add_flag("--json", json, "Print JSON");

  std::string bbox, point;
  double radius = 10.0;
  auto* query_cmd = app.add_subcommand("query", "Segments inside a box or around a point");
  query_cmd->add_option("--db", db, "Map store file")->required();
  query_cmd->add_option("map_id", map_id, "Map id")->required();
  add_version(query_cmd, "Held version to query (default: the latest)");
  auto* bbox_opt = query_cmd->add_option("--bbox", bbox, "MIN_X,MIN_Y,MAX_X,MAX_Y in the map frame (m)");
  query_cmd->add_option("--point", point, "X,Y in the map frame (m)")->excludes(bbox_opt);
  query_cmd->add_option("--radius", radius, "Half-size of the box around --point (m)")->default_val(10.0);
  query_cmd->add_flag("--json", json, "Print JSON");

  std::string output;
  GeoJsonOptions geojson;
  auto* export_cmd = app.add_subcommand("export", "Write a map's lanes as GeoJSON");
  export_cmd->add_option("--db", db, "Map store file")->required();
  export_cmd->add_option("map_id", map_id, "Map id")->required();
  add_version(export_cmd, "Held version to export (default: the latest)");
  export_cmd->add_option("-o,--output", output, "Output file (default: stdout)");
  export_cmd->add_flag("--local", geojson.local_coordinates, "Local metres even for geodetic maps");
  export_cmd->add_flag("--boundaries", geojson.include_boundaries, "Also export lane boundaries");

  std::vector<std::string> validate_ids;
  auto* validate_cmd = app.add_subcommand(
      "validate", "Check maps for dangling references, zero-length lanes, disconnected parts");
  validate_cmd->add_option("--db", db, "Map store file")->required();
  validate_cmd->add_option("map_ids", validate_ids,
                           "Maps to check (default: every held version of every map, plus store "
                           "integrity)");
  add_version(validate_cmd, "Held version of the named maps to check (default: the latest)");

  auto* delete_cmd = app.add_subcommand("delete", "Delete a map");
  delete_cmd->add_option("--db", db, "Map store file")->required();
  delete_cmd->add_option("map_id", map_id, "Map id")->required();
  add_version(delete_cmd, "Delete only this held version (default: every version)");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
  if (*ingest_cmd) return RunIngest(db, ingest);
  if (*publish_cmd) return RunPublish(root, publish, keep);
  if (*list_cmd) return RunList(db, json);
  if (*versions_cmd) return RunVersions(db, map_id, json);
  if (*info_cmd) return RunInfo(db, map_id, version, json);
  if (*query_cmd) return RunQuery(db, map_id, version, bbox, point, radius, json);
  if (*export_cmd) return RunExport(db, map_id, version, output, geojson);
  if (*validate_cmd) {
    if (version > 0 && validate_ids.empty()) {
      std::cerr << "lanercnn-map: error: validate --version needs a MAP_ID\n";
      return 2;
    }
    return RunValidate(db, validate_ids, version);
  }
  if (*delete_cmd) return RunDelete(db, map_id, version);
  return 2;
}
