// MapStore: the SQLite map database.
//
// One file holds any number of maps, each under a map id. A map is stored as
// its lanes (attributes and exact double-precision geometry), lane relations,
// 1 m segments with their left/right node neighbours, and an R*Tree over the
// segment boxes. The R*Tree is three-dimensional: (map key, x, y), so a box
// query touches only one map's entries however many maps share the file.
//
// Promises:
//  - Ingest is one transaction. A failed ingest leaves the store exactly as it
//    was; re-ingesting an id replaces the map atomically and bumps its
//    version. Readers see the old map or the new one, never a mix (WAL mode,
//    and every read runs inside one read transaction).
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

inline constexpr int kSchemaVersion = 1;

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
  };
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
  // Stores `graph` under request.map_id, replacing any map with that id.
  absl::StatusOr<MapInfo> Ingest(const IngestRequest& request, const LaneGraph& graph,
                                 const ProgressFn& progress = nullptr);
  absl::StatusOr<std::vector<MapInfo>> ListMaps();
  absl::StatusOr<MapInfo> GetMap(std::string_view map_id);
  // NotFound when there is no such map.
  absl::Status DeleteMap(std::string_view map_id);

  // The lanes and relations of a stored map, as the importer produced them.
  absl::StatusOr<LaneGraph> LoadLaneGraph(std::string_view map_id);
  // Segments whose box intersects `box`, refined exactly.
  absl::StatusOr<std::vector<StoredSegment>> QuerySegments(std::string_view map_id,
                                                           const Box2& box);
  // The in-memory lane graph of `box` (see region_graph.h).
  absl::StatusOr<RegionGraph> LoadRegion(std::string_view map_id, const Box2& box,
                                         const RegionOptions& options = {});

  absl::StatusOr<ValidationReport> ValidateMap(std::string_view map_id);
  // SQLite integrity and foreign-key checks plus our own cross-table checks.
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
