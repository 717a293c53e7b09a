// MapStore: the SQLite map database.
//
// One file holds any number of maps, each under a map id. A map is stored as
// its lanes (attributes and exact double-precision geometry), lane relations,
// 1 m segments with their left/right node neighbours, and an R*Tree over the
// segment boxes. The R*Tree is three-dimensional: (map key, x, y), so a box
// query touches only one map's entries however many maps share the file.
//
// Versions: each ingest of a map id stores a new version (1, 2, ...; versions
// of one id strictly increase over the store's life, even across DeleteMap),
// and the store holds the newest `keep_versions` versions of each id side by
// side (Options::keep_versions, default 3; 1 keeps only the latest). Every
// read takes an optional version; unset reads the latest held version.
//
// Promises:
//  - Ingest is one transaction: it writes the new version and prunes the
//    versions beyond keep_versions (the oldest first). A failed ingest leaves
//    the store exactly as it was, every version included.
//  - Every read (GetMap, LoadLaneGraph, QuerySegments, LoadRegion) runs inside
//    one read transaction (WAL), so it sees one snapshot: a version that a
//    concurrent ingest prunes is either read whole or not found, never half
//    read. A read that has started finishes on its snapshot. What a caller
//    holds in memory (a RegionGraph, a LaneGraph) is never touched by a
//    prune; a caller that reads a version in several calls (first GetMap,
//    then LoadRegion) must expect NotFound from a later call once the version
//    is pruned in between, and pins the version it resolved so that it never
//    mixes two versions.
//  - A missing version is NotFound: "no map with id 'x'" when the id has no
//    version at all, "map 'x' has no version 3 (it holds 7, 6, 5)" otherwise.
//  - Only prepared statements with bound parameters touch the database; no
//    caller-supplied text ever becomes SQL.
//  - Thread-safe: each call borrows one of a pool of connections.
#ifndef LANERCNN_MAPDB_MAP_STORE_H_
#define LANERCNN_MAPDB_MAP_STORE_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <condition_variable>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "lanercnn/mapdb/importer.h"
#include "lanercnn/mapdb/lane_graph.h"
#include "lanercnn/mapdb/region_graph.h"
#include "lanercnn/mapdb/segmentation.h"

struct sqlite3;

namespace lanercnn::mapdb {

// Version 2 holds several versions per map id (maps is unique on
// (map_id, version)); a version-1 store (one version per id) is migrated in
// place when it is opened writable, and read as it is when opened read-only.
inline constexpr int kSchemaVersion = 2;

// The number of versions of each map id a store keeps unless told otherwise.
inline constexpr int kDefaultKeepVersions = 3;

struct MapInfo {
  std::string map_id;
  int64_t version = 0;
  MapFormat format = MapFormat::kUnspecified;
  std::string source_name;
  std::string source_sha256;
  MapFrame frame;
  Box2 bbox;
  int64_t lane_count = 0;
  int64_t segment_count = 0;
  int64_t relation_count = 0;
  int64_t inferred_relation_count = 0;
  std::vector<std::string> warnings;
  std::string ingested_at;  // ISO 8601 UTC.
  double ingest_seconds = 0.0;
};

struct IngestRequest {
  std::string map_id;
  MapFormat format = MapFormat::kUnspecified;
  std::string source_name;
  std::string source_sha256;
  double parse_seconds = 0.0;  // Added to the stored ingest time.
  SegmentationOptions segmentation;
  // Versions of this map id to hold after the ingest, the new one included;
  // 0: the store's Options::keep_versions.
  int keep_versions = 0;
};

// A stored segment returned by QuerySegments.
struct StoredSegment {
  int32_t map_index = 0;
  int32_t lane_index = 0;
  std::string lane_source_id;
  int32_t index_in_lane = 0;
  Point2 start;
  Point2 end;
};

struct RegionOptions {
  // Load every node of each lane the box touches (LaneGCN keeps whole lanes)
  // instead of only the nodes inside the box.
  bool whole_lanes = false;
};

struct IntegrityReport {
  std::vector<std::string> problems;  // Empty when the store is consistent.
};

// Problems and statistics of one stored map (`lanercnn-map validate`).
struct ValidationReport {
  int64_t map_version = 0;  // The version checked.
  std::vector<std::string> errors;
  std::vector<std::string> warnings;
  int64_t connected_components = 0;  // Weakly connected, over all lane relations.
  int64_t isolated_lanes = 0;        // Lanes with no relation at all.
  int64_t lanes_without_successor = 0;
  int64_t lanes_without_predecessor = 0;
};

class MapStore {
 public:
  struct Options {
    bool read_only = false;
    bool create_if_missing = true;
    int max_connections = 8;
    // Versions of each map id that Ingest keeps (>= 1); older ones are pruned
    // in the ingest's transaction.
    int keep_versions = kDefaultKeepVersions;
  };
  // A writable open of a version-1 store migrates it in place to version 2,
  // in one transaction (its maps keep their versions); a read-only open reads
  // a version-1 store as it is. A store of a newer schema is refused, naming
  // the path and both versions.
  //
  // A read-only open through a symbolic link (the `current` link of
  // lanercnn-map publish) treats the store as a published snapshot: all
  // max_connections connections are opened at once on the release the link
  // points at, read immutable, and kept until the store is closed (callers
  // beyond them wait for one) — so re-pointing the link (a new release) or
  // deleting the old release does not change what the store reads.
  static absl::StatusOr<std::unique_ptr<MapStore>> Open(const std::string& path, Options options);
  static absl::StatusOr<std::unique_ptr<MapStore>> Open(const std::string& path) {
    return Open(path, Options{});
  }
  ~MapStore();

  using ProgressFn = std::function<void(std::string_view stage, double fraction)>;
  // Stores `graph` as the next version of request.map_id, then prunes the
  // versions beyond keep_versions (request's, else the store's), all in one
  // transaction. `pruned_versions`, when given, receives the versions pruned
  // (newest first).
  absl::StatusOr<MapInfo> Ingest(const IngestRequest& request, const LaneGraph& graph,
                                 const ProgressFn& progress = nullptr,
                                 std::vector<int64_t>* pruned_versions = nullptr);
  // The latest held version of each map id, ordered by id.
  absl::StatusOr<std::vector<MapInfo>> ListMaps();
  // Every held version of `map_id`, newest first; NotFound when it has none.
  absl::StatusOr<std::vector<MapInfo>> ListMapVersions(std::string_view map_id);
  // `version` unset: the latest. See the header comment for NotFound.
  absl::StatusOr<MapInfo> GetMap(std::string_view map_id,
                                 std::optional<int64_t> version = std::nullopt);
  // Deletes every version of `map_id`; NotFound when it has none.
  absl::Status DeleteMap(std::string_view map_id);
  // Deletes one held version (the latest becomes the newest remaining one);
  // NotFound when it is not held.
  absl::Status DeleteMapVersion(std::string_view map_id, int64_t version);

  // The lanes and relations of a stored map, as the importer produced them.
  absl::StatusOr<LaneGraph> LoadLaneGraph(std::string_view map_id,
                                          std::optional<int64_t> version = std::nullopt);
  // Segments whose box intersects `box`, refined exactly.
  absl::StatusOr<std::vector<StoredSegment>> QuerySegments(
      std::string_view map_id, const Box2& box, std::optional<int64_t> version = std::nullopt);
  // The in-memory lane graph of `box` (see region_graph.h); its map_version()
  // is the version read.
  absl::StatusOr<RegionGraph> LoadRegion(std::string_view map_id, const Box2& box,
                                         const RegionOptions& options = {},
                                         std::optional<int64_t> version = std::nullopt);

  absl::StatusOr<ValidationReport> ValidateMap(std::string_view map_id,
                                               std::optional<int64_t> version = std::nullopt);
  // SQLite integrity and foreign-key checks plus our own cross-table checks
  // (counts, spatial index, and every held version within its id's last
  // issued version).
  absl::StatusOr<IntegrityReport> CheckIntegrity();

  const std::string& path() const { return path_; }
  // The release a snapshot store reads ("" unless the store was opened
  // read-only through a symbolic link: see Open).
  const std::string& release() const { return release_; }

  // Moves the whole store into its main file and leaves WAL mode, so the file
  // can be published as a snapshot (copied, renamed, opened immutable).
  // Call with no other connection of this store in use.
  absl::Status Seal();

 private:
  class Connection;
  class Lease;
  MapStore(std::string path, Options options);
  absl::StatusOr<Lease> Borrow();
  // FailedPrecondition naming the path when the store is open read-only.
  absl::Status RefuseReadOnly() const;
  void Return(std::unique_ptr<Connection> c);

  std::string path_;
  Options options_;
  std::string release_;  // A snapshot's release ("" otherwise).
  std::condition_variable pool_returned_;
  std::mutex pool_mutex_;
  std::vector<std::unique_ptr<Connection>> pool_;
};

// Map ids: 1-128 characters from [A-Za-z0-9_.-], not starting with '.' or '-'.
absl::Status ValidateMapId(std::string_view map_id);

// Lowercase hex SHA-256 of `bytes` (for the source file fingerprint).
std::string Sha256Hex(std::string_view bytes);

}  // namespace lanercnn::mapdb

#endif  // LANERCNN_MAPDB_MAP_STORE_H_
