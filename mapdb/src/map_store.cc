// SQLite implementation of MapStore. Schema and invariants: docs/mapdb.md.
#include "lanercnn/mapdb/map_store.h"

#include <errno.h>
#include <openssl/evp.h>
#include <sqlite3.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <map>
#include <numeric>
#include <unordered_map>
#include <utility>

#include <nlohmann/json.hpp>

#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "sqlite_util.h"

namespace lanercnn::mapdb {

using sqlite::Exec;
using sqlite::Statement;

namespace {

// The `maps` table of schema 2: one row per held version. Shared by the schema
// and the migration from schema 1, which rebuilds the table to this shape.
#define LANERCNN_MAPS_TABLE_COLUMNS "(" \
  "map_key        INTEGER PRIMARY KEY AUTOINCREMENT," \
  "map_id         TEXT NOT NULL," \
  "version        INTEGER NOT NULL," \
  "format         TEXT NOT NULL," \
  "source_name    TEXT NOT NULL," \
  "source_sha256  TEXT NOT NULL," \
  "frame_json     TEXT NOT NULL," \
  "min_x REAL NOT NULL, min_y REAL NOT NULL, max_x REAL NOT NULL, max_y REAL NOT NULL," \
  "lane_count              INTEGER NOT NULL," \
  "segment_count           INTEGER NOT NULL," \
  "relation_count          INTEGER NOT NULL," \
  "inferred_relation_count INTEGER NOT NULL," \
  "warnings_json  TEXT NOT NULL," \
  "ingested_at    TEXT NOT NULL," \
  "ingest_seconds REAL NOT NULL," \
  "UNIQUE(map_id, version))"

constexpr char kSchema[] = R"sql(
CREATE TABLE IF NOT EXISTS schema_info(
  key   TEXT PRIMARY KEY,
  value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS map_versions(
  map_id       TEXT PRIMARY KEY,
  last_version INTEGER NOT NULL);
CREATE TABLE IF NOT EXISTS maps)sql" LANERCNN_MAPS_TABLE_COLUMNS R"sql(;
CREATE TABLE IF NOT EXISTS lanes(
  lane_key        INTEGER PRIMARY KEY,  -- (map_key << 32) | lane_index
  map_key         INTEGER NOT NULL REFERENCES maps(map_key) ON DELETE CASCADE,
  lane_index      INTEGER NOT NULL,
  source_id       TEXT NOT NULL,
  turn            INTEGER NOT NULL,
  is_intersection INTEGER NOT NULL,
  traffic_control INTEGER NOT NULL,
  lane_type       INTEGER NOT NULL,
  speed_limit_mps REAL,
  centerline      BLOB NOT NULL,        -- little-endian float64 x, y pairs
  left_boundary   BLOB,
  right_boundary  BLOB,
  first_segment   INTEGER NOT NULL,
  segment_count   INTEGER NOT NULL);
CREATE INDEX IF NOT EXISTS lanes_by_map ON lanes(map_key);
CREATE TABLE IF NOT EXISTS lane_relations(
  map_key        INTEGER NOT NULL REFERENCES maps(map_key) ON DELETE CASCADE,
  from_lane      INTEGER NOT NULL,
  type           INTEGER NOT NULL,      -- 0 successor, 1 left, 2 right
  to_lane        INTEGER NOT NULL,
  same_direction INTEGER NOT NULL,
  inferred       INTEGER NOT NULL,
  PRIMARY KEY(map_key, from_lane, type, to_lane)) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS segments(
  segment_key   INTEGER PRIMARY KEY,    -- (map_key << 32) | map node index
  map_key       INTEGER NOT NULL REFERENCES maps(map_key) ON DELETE CASCADE,
  lane_index    INTEGER NOT NULL,
  index_in_lane INTEGER NOT NULL,
  x0 REAL NOT NULL, y0 REAL NOT NULL, x1 REAL NOT NULL, y1 REAL NOT NULL,
  left_node     INTEGER,               -- map node index of the left neighbour node
  right_node    INTEGER);
CREATE INDEX IF NOT EXISTS segments_by_map ON segments(map_key);
CREATE VIRTUAL TABLE IF NOT EXISTS rtree_segments USING rtree(
  id, min_map, max_map, min_x, max_x, min_y, max_y);
)sql";

// Schema 1 -> 2: `maps` was unique on map_id alone. SQLite cannot drop a
// constraint, so the table is rebuilt (SQLite's documented procedure, run with
// foreign keys off so that dropping the old table cascades nothing; lanes,
// relations and segments keep referring to `maps` by name, and by the same
// map_key values). The R*Tree is keyed by map_key and needs no change.
constexpr char kMigrateV1ToV2[] = "CREATE TABLE maps_v2" LANERCNN_MAPS_TABLE_COLUMNS R"sql(;
INSERT INTO maps_v2(map_key, map_id, version, format, source_name, source_sha256, frame_json,
  min_x, min_y, max_x, max_y, lane_count, segment_count, relation_count,
  inferred_relation_count, warnings_json, ingested_at, ingest_seconds)
SELECT map_key, map_id, version, format, source_name, source_sha256, frame_json,
  min_x, min_y, max_x, max_y, lane_count, segment_count, relation_count,
  inferred_relation_count, warnings_json, ingested_at, ingest_seconds FROM maps;
DROP TABLE maps;
ALTER TABLE maps_v2 RENAME TO maps;
UPDATE schema_info SET value = '2' WHERE key = 'schema_version';
)sql";
static_assert(kSchemaVersion == 2, "write the migration to the new schema version");
#undef LANERCNN_MAPS_TABLE_COLUMNS

int64_t Key(int64_t map_key, int64_t index) { return (map_key << 32) | index; }

std::string PackPolyline(const Polyline& line) {
  std::string out(line.size() * 2 * sizeof(double), '\0');
  char* p = out.data();
  for (const Point2& pt : line) {
    std::memcpy(p, &pt.x, sizeof(double));
    std::memcpy(p + sizeof(double), &pt.y, sizeof(double));
    p += 2 * sizeof(double);
  }
  return out;
}

Polyline UnpackPolyline(std::string_view blob) {
  Polyline line(blob.size() / (2 * sizeof(double)));
  const char* p = blob.data();
  for (Point2& pt : line) {
    std::memcpy(&pt.x, p, sizeof(double));
    std::memcpy(&pt.y, p + sizeof(double), sizeof(double));
    p += 2 * sizeof(double);
  }
  return line;
}

nlohmann::json FrameToJson(const MapFrame& f) {
  nlohmann::json j = {{"kind", f.kind},
                      {"utm_zone", f.utm_zone},
                      {"utm_north", f.utm_north},
                      {"origin_x", f.origin_x},
                      {"origin_y", f.origin_y},
                      {"proj_definition", f.proj_definition},
                      {"description", f.description}};
  if (f.origin_lat) j["origin_lat"] = *f.origin_lat;
  if (f.origin_lon) j["origin_lon"] = *f.origin_lon;
  // Keys added with the Autoware projectors; absent in older rows, so the
  // JSON text keeps old stores readable without a schema change.
  if (f.origin_alt) j["origin_alt"] = *f.origin_alt;
  if (!f.mgrs_grid.empty()) j["mgrs_grid"] = f.mgrs_grid;
  if (!f.vertical_datum.empty()) j["vertical_datum"] = f.vertical_datum;
  return j;
}

MapFrame FrameFromJson(const std::string& text) {
  MapFrame f;
  const auto j = nlohmann::json::parse(text, nullptr, false);
  if (!j.is_object()) return f;
  f.kind = j.value("kind", "local");
  f.utm_zone = j.value("utm_zone", 0);
  f.utm_north = j.value("utm_north", true);
  f.origin_x = j.value("origin_x", 0.0);
  f.origin_y = j.value("origin_y", 0.0);
  f.proj_definition = j.value("proj_definition", "");
  f.description = j.value("description", "");
  if (j.contains("origin_lat") && j["origin_lat"].is_number()) f.origin_lat = j["origin_lat"];
  if (j.contains("origin_lon") && j["origin_lon"].is_number()) f.origin_lon = j["origin_lon"];
  if (j.contains("origin_alt") && j["origin_alt"].is_number()) f.origin_alt = j["origin_alt"];
  f.mgrs_grid = j.value("mgrs_grid", "");
  f.vertical_datum = j.value("vertical_datum", "");
  return f;
}

std::string NowIso8601() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

void Extend(Box2& box, bool& empty, const Polyline& line) {
  for (const Point2& p : line) {
    if (empty) {
      box = {p.x, p.y, p.x, p.y};
      empty = false;
    } else {
      box.min_x = std::min(box.min_x, p.x);
      box.min_y = std::min(box.min_y, p.y);
      box.max_x = std::max(box.max_x, p.x);
      box.max_y = std::max(box.max_y, p.y);
    }
  }
}

#define LANERCNN_RETURN_IF_ERROR(expr)   \
  do {                                   \
    if (absl::Status _s = (expr); !_s.ok()) return _s; \
  } while (0)

#define LANERCNN_ASSIGN_OR_RETURN(lhs, expr) \
  auto lhs##_or = (expr);                     \
  if (!lhs##_or.ok()) return lhs##_or.status(); \
  auto lhs = std::move(*lhs##_or)

// Rolls back unless Commit() succeeded.
class Transaction {
 public:
  explicit Transaction(sqlite3* db) : db_(db) {}
  ~Transaction() {
    if (open_) Exec(db_, "ROLLBACK").IgnoreError();
  }
  absl::Status Begin(bool write) {
    LANERCNN_RETURN_IF_ERROR(write ? Exec(db_, "BEGIN IMMEDIATE") : Exec(db_, "BEGIN"));
    open_ = true;
    return absl::OkStatus();
  }
  absl::Status Commit() {
    LANERCNN_RETURN_IF_ERROR(Exec(db_, "COMMIT"));
    open_ = false;
    return absl::OkStatus();
  }

 private:
  sqlite3* db_;
  bool open_ = false;
};

// The folder that holds (or would hold) the store's file and its -wal/-shm.
std::string StoreFolder(const std::string& path) {
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  return parent.empty() ? std::string(".") : parent.string();
}

// 0 when the store's folder may be written, else why not (errno of access).
int FolderWriteError(const std::string& path) {
  return access(StoreFolder(path).c_str(), W_OK) == 0 ? 0 : errno;
}

// file: URI of `path` with immutable=1 (SQLite's URI escaping: '%', '?', '#').
std::string ImmutableUri(const std::string& path) {
  std::string uri = "file:";
  for (char ch : path) {
    if (ch == '%' || ch == '?' || ch == '#') {
      uri += absl::StrFormat("%%%02X", static_cast<unsigned char>(ch));
    } else {
      uri += ch;
    }
  }
  return uri + "?immutable=1";
}

// A writable store needs to write its folder (the file, -wal and -shm).
absl::Status CheckWritable(const std::string& path) {
  const int error = FolderWriteError(path);
  if (error == EROFS) {
    return absl::PermissionDeniedError(absl::StrFormat(
        "map store %s is on a read-only file system, so it cannot be written; open it read-only "
        "(lanercnn-server --read-only; lanercnn-map's list, info, lanes and validate read it) or "
        "copy it to writable storage",
        path));
  }
  if (error == EACCES) {
    return absl::PermissionDeniedError(absl::StrFormat(
        "map store %s: no permission to write its folder %s (SQLite writes the file, -wal and -shm "
        "there); open it read-only or fix the permissions",
        path, StoreFolder(path)));
  }
  return absl::OkStatus();  // Writable, or missing: SQLite's own message names that.
}

}  // namespace

absl::Status ValidateMapId(std::string_view map_id) {
  if (map_id.empty() || map_id.size() > 128) {
    return absl::InvalidArgumentError(
        absl::StrFormat("map id must have 1 to 128 characters (got %d)", map_id.size()));
  }
  if (map_id.front() == '.' || map_id.front() == '-') {
    return absl::InvalidArgumentError(
        absl::StrFormat("map id '%s' must not start with '.' or '-'", map_id));
  }
  for (char c : map_id) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '-' || c == '.';
    if (!ok) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "map id '%s' has a character outside [A-Za-z0-9_.-]", map_id));
    }
  }
  return absl::OkStatus();
}

std::string Sha256Hex(std::string_view bytes) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_Digest(bytes.data(), bytes.size(), digest, &len, EVP_sha256(), nullptr);
  std::string hex;
  hex.reserve(2 * len);
  for (unsigned int i = 0; i < len; ++i) hex += absl::StrFormat("%02x", digest[i]);
  return hex;
}

// One SQLite connection and its cached prepared statements.
class MapStore::Connection {
 public:
  ~Connection() {
    statements_.clear();
    sqlite3_close_v2(db_);
  }
  // `pinned` (non-empty) is the file to open instead of `path`: a
  // snapshot's release (see MapStore::Open).
  static absl::StatusOr<std::unique_ptr<Connection>> Open(const std::string& path,
                                                          const Options& options,
                                                          const std::string& pinned = "") {
    auto c = std::unique_ptr<Connection>(new Connection());
    int flags = SQLITE_OPEN_NOMUTEX;
    flags |= options.read_only ? SQLITE_OPEN_READONLY : SQLITE_OPEN_READWRITE;
    if (!options.read_only && options.create_if_missing) flags |= SQLITE_OPEN_CREATE;
    std::string name = path;
    if (!pinned.empty()) {
      // Never written again: no locks, no -shm, and the same release for
      // every connection whatever the path points at later.
      name = ImmutableUri(pinned);
      flags |= SQLITE_OPEN_URI;
    } else if (options.read_only && FolderWriteError(path) == EROFS) {
      // A WAL store needs its -shm file, which read-only media cannot hold;
      // nothing can change the file there, so SQLite may treat it as
      // immutable and read it without one.
      name = ImmutableUri(path);
      flags |= SQLITE_OPEN_URI;
    }
    if (sqlite3_open_v2(name.c_str(), &c->db_, flags, nullptr) != SQLITE_OK) {
      absl::Status s = c->db_ ? sqlite::Error(c->db_, absl::StrFormat("open map store %s", path))
                              : absl::InternalError("sqlite3_open_v2 out of memory");
      if ((sqlite3_errcode(c->db_) & 0xff) == SQLITE_CANTOPEN) {
        s = absl::NotFoundError(absl::StrFormat(
            "cannot open map store %s (missing file or directory, or no permission)", path));
      }
      return s;
    }
    sqlite3_extended_result_codes(c->db_, 1);
    sqlite3_busy_timeout(c->db_, 5000);
    LANERCNN_RETURN_IF_ERROR(Exec(c->db_, "PRAGMA foreign_keys = ON"));
    return c;
  }
  sqlite3* db() const { return db_; }
  // A statement stepped to a row but never reset keeps its read snapshot
  // open: the connection would go on seeing an old map, and its next
  // BEGIN IMMEDIATE fails with SQLITE_BUSY_SNAPSHOT. Every connection is
  // reset before it goes back to the pool.
  void ResetAll() {
    for (auto& [sql, statement] : statements_) statement.Reset();
  }
  // Prepared once per connection, keyed by the literal's address.
  absl::StatusOr<Statement*> Get(sqlite::SqlText sql) {
    auto it = statements_.find(sql.c_str());
    if (it == statements_.end()) {
      Statement s;
      LANERCNN_RETURN_IF_ERROR(s.Prepare(db_, sql));
      it = statements_.emplace(sql.c_str(), std::move(s)).first;
    }
    it->second.Reset();
    return &it->second;
  }

 private:
  Connection() = default;
  sqlite3* db_ = nullptr;
  std::map<const char*, Statement> statements_;
};

// A connection borrowed from the pool, returned on destruction.
class MapStore::Lease {
 public:
  Lease(MapStore* store, std::unique_ptr<Connection> c) : store_(store), c_(std::move(c)) {}
  Lease(Lease&& o) noexcept = default;
  ~Lease() {
    if (c_) store_->Return(std::move(c_));
  }
  Connection* operator->() const { return c_.get(); }

 private:
  MapStore* store_;
  std::unique_ptr<Connection> c_;
};

MapStore::MapStore(std::string path, Options options)
    : path_(std::move(path)), options_(options) {}
MapStore::~MapStore() = default;

absl::Status MapStore::Seal() {
  if (options_.read_only) return absl::FailedPreconditionError("Seal needs a writable store");
  LANERCNN_ASSIGN_OR_RETURN(c, Borrow());
  // Everything into the main file, then rollback-journal mode: the file
  // alone holds the store, as an immutable reader needs.
  LANERCNN_RETURN_IF_ERROR(Exec(c->db(), "PRAGMA wal_checkpoint(TRUNCATE)"));
  LANERCNN_RETURN_IF_ERROR(Exec(c->db(), "PRAGMA journal_mode = DELETE"));
  return absl::OkStatus();
}

namespace {

// The schema_version of an existing store; "" when the file has no schema_info
// table yet (a new store).
template <typename Conn>
absl::StatusOr<std::string> ReadSchemaVersion(Conn& c) {
  LANERCNN_ASSIGN_OR_RETURN(table, c->Get(
      "SELECT count(*) FROM sqlite_master WHERE type = 'table' AND name = 'schema_info'"));
  LANERCNN_ASSIGN_OR_RETURN(has_table, table->Step());
  const bool exists = has_table && table->Int(0) != 0;
  table->Reset();  // A statement left on a row would block the migration's DROP TABLE.
  if (!exists) return std::string();
  LANERCNN_ASSIGN_OR_RETURN(stmt, c->Get(
      "SELECT value FROM schema_info WHERE key = 'schema_version'"));
  LANERCNN_ASSIGN_OR_RETURN(row, stmt->Step());
  std::string version = row ? stmt->Text(0) : std::string();
  stmt->Reset();
  return version;
}

absl::Status UnknownSchema(const std::string& path, const std::string& version) {
  return absl::FailedPreconditionError(absl::StrFormat(
      "%s has schema version %s; this build reads versions 1 and %d (a version-1 store is "
      "migrated when opened writable)",
      path, version, kSchemaVersion));
}

}  // namespace

absl::StatusOr<std::unique_ptr<MapStore>> MapStore::Open(const std::string& path,
                                                         Options options) {
  auto store = std::unique_ptr<MapStore>(new MapStore(path, options));
  if (!options.read_only) LANERCNN_RETURN_IF_ERROR(CheckWritable(path));
  std::error_code link_error;
  if (options.read_only && std::filesystem::is_symlink(path, link_error)) {
    // A published snapshot (lanercnn-map publish): every connection is
    // opened now, on the release the link points at, and kept, so that
    // re-pointing the link or deleting an old release never changes what
    // this store reads (an open file outlives its name).
    std::error_code ec;
    const std::filesystem::path release = std::filesystem::canonical(path, ec);
    if (ec) {
      return absl::NotFoundError(absl::StrFormat(
          "cannot open map store %s: the link points at %s, which does not exist", path,
          std::filesystem::read_symlink(path, ec).string()));
    }
    store->release_ = release.string();
  }
  if (options.keep_versions < 1) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "map store %s: keep_versions must be >= 1 (got %d)", path, options.keep_versions));
  }
  LANERCNN_ASSIGN_OR_RETURN(c, Connection::Open(path, options, store->release_));
  if (!options.read_only) {
    LANERCNN_RETURN_IF_ERROR(Exec(c->db(), "PRAGMA journal_mode = WAL"));
    LANERCNN_RETURN_IF_ERROR(Exec(c->db(), "PRAGMA synchronous = NORMAL"));
    // The migration rebuilds `maps`; with foreign keys on, dropping the old
    // table would cascade into every lane. (The pragma is a no-op inside a
    // transaction, hence here.)
    LANERCNN_RETURN_IF_ERROR(Exec(c->db(), "PRAGMA foreign_keys = OFF"));
    Transaction tx(c->db());
    LANERCNN_RETURN_IF_ERROR(tx.Begin(true));
    // Read inside the write transaction: two writers opening a version-1
    // store at once migrate it once.
    LANERCNN_ASSIGN_OR_RETURN(stored, ReadSchemaVersion(c));
    if (stored == "1") {
      if (absl::Status s = Exec(c->db(), kMigrateV1ToV2); !s.ok()) {
        return absl::Status(s.code(), absl::StrFormat(
            "map store %s: migrating schema version 1 to %d failed, the store is unchanged: %s",
            path, kSchemaVersion, sqlite3_errmsg(c->db())));
      }
      LANERCNN_ASSIGN_OR_RETURN(fk, c->Get("PRAGMA foreign_key_check"));
      LANERCNN_ASSIGN_OR_RETURN(dangling, fk->Step());
      if (dangling) {
        return absl::DataLossError(absl::StrFormat(
            "map store %s: migrating schema version 1 to %d found table %s row %d referring to "
            "a missing map; the store is unchanged (lanercnn-map validate --db %s)",
            path, kSchemaVersion, fk->Text(0), fk->Int(1), path));
      }
    } else if (!stored.empty() && stored != std::to_string(kSchemaVersion)) {
      return UnknownSchema(path, stored);
    }
    LANERCNN_RETURN_IF_ERROR(Exec(c->db(), kSchema));
    LANERCNN_ASSIGN_OR_RETURN(stmt, c->Get("INSERT OR IGNORE INTO schema_info(key, value) "
                                           "VALUES('schema_version', ?1)"));
    stmt->Bind(1, std::to_string(kSchemaVersion));
    LANERCNN_RETURN_IF_ERROR(stmt->Run());
    LANERCNN_RETURN_IF_ERROR(tx.Commit());
    LANERCNN_RETURN_IF_ERROR(Exec(c->db(), "PRAGMA foreign_keys = ON"));
  }
  {
    auto stmt = c->Get("SELECT value FROM schema_info WHERE key = 'schema_version'");
    if (!stmt.ok()) {
      return absl::FailedPreconditionError(absl::StrFormat(
          "%s is not a lanercnn map store (%s)", path, stmt.status().message()));
    }
    LANERCNN_ASSIGN_OR_RETURN(row, (*stmt)->Step());
    if (!row) return absl::FailedPreconditionError(absl::StrFormat("%s has no schema version", path));
    const std::string version = (*stmt)->Text(0);
    // Version 1 is read as it is: every query of this build also reads its
    // layout (one version per id).
    if (version != std::to_string(kSchemaVersion) && !(options.read_only && version == "1")) {
      return UnknownSchema(path, version);
    }
  }
  c->ResetAll();  // No statement of the setup may keep a read snapshot open.
  store->pool_.push_back(std::move(c));
  if (!store->release_.empty()) {
    for (int i = 1; i < std::max(options.max_connections, 1); ++i) {
      LANERCNN_ASSIGN_OR_RETURN(more, Connection::Open(path, options, store->release_));
      store->pool_.push_back(std::move(more));
    }
  }
  return store;
}

absl::Status MapStore::RefuseReadOnly() const {
  if (!options_.read_only) return absl::OkStatus();
  return absl::FailedPreconditionError(absl::StrFormat("map store %s is open read-only", path_));
}

absl::StatusOr<MapStore::Lease> MapStore::Borrow() {
  if (!release_.empty()) {
    // A snapshot never opens a connection later (its release may be gone by
    // then): a caller waits for one of the connections opened with the store.
    std::unique_lock<std::mutex> lock(pool_mutex_);
    pool_returned_.wait(lock, [this] { return !pool_.empty(); });
    auto c = std::move(pool_.back());
    pool_.pop_back();
    return Lease(this, std::move(c));
  }
  {
    std::lock_guard<std::mutex> lock(pool_mutex_);
    if (!pool_.empty()) {
      auto c = std::move(pool_.back());
      pool_.pop_back();
      return Lease(this, std::move(c));
    }
  }
  LANERCNN_ASSIGN_OR_RETURN(c, Connection::Open(path_, options_, release_));
  return Lease(this, std::move(c));
}

void MapStore::Return(std::unique_ptr<Connection> c) {
  c->ResetAll();
  std::lock_guard<std::mutex> lock(pool_mutex_);
  if (!release_.empty() || static_cast<int>(pool_.size()) < options_.max_connections) {
    pool_.push_back(std::move(c));
    pool_returned_.notify_one();
  }
}

namespace {

#define LANERCNN_SELECT_MAP_COLUMNS                                                                 \
  "SELECT map_key, map_id, version, format, source_name, source_sha256, frame_json, min_x, "    \
  "min_y, max_x, max_y, lane_count, segment_count, relation_count, inferred_relation_count, "   \
  "warnings_json, ingested_at, ingest_seconds FROM maps"

MapInfo ReadMapInfo(const Statement& s) {
  MapInfo info;
  info.map_id = s.Text(1);
  info.version = s.Int(2);
  info.format = ParseMapFormat(s.Text(3)).value_or(MapFormat::kUnspecified);
  info.source_name = s.Text(4);
  info.source_sha256 = s.Text(5);
  info.frame = FrameFromJson(s.Text(6));
  info.bbox = {s.Double(7), s.Double(8), s.Double(9), s.Double(10)};
  info.lane_count = s.Int(11);
  info.segment_count = s.Int(12);
  info.relation_count = s.Int(13);
  info.inferred_relation_count = s.Int(14);
  const auto warnings = nlohmann::json::parse(s.Text(15), nullptr, false);
  if (warnings.is_array()) {
    for (const auto& w : warnings) {
      if (w.is_string()) info.warnings.push_back(w.get<std::string>());
    }
  }
  info.ingested_at = s.Text(16);
  info.ingest_seconds = s.Double(17);
  return info;
}

// The attribute columns turn, is_intersection, traffic_control, lane_type,
// speed_limit_mps, starting at column `first`.
LaneAttributes ReadLaneAttributes(const Statement& s, int first) {
  LaneAttributes a;
  a.turn = static_cast<TurnDirection>(s.Int(first));
  a.is_intersection = s.Int(first + 1) != 0;
  a.traffic_control = static_cast<TrafficControl>(s.Int(first + 2));
  a.lane_type = static_cast<LaneType>(s.Int(first + 3));
  if (!s.IsNull(first + 4)) a.speed_limit_mps = s.Double(first + 4);
  return a;
}

absl::Status CheckVersion(std::string_view map_id, std::optional<int64_t> version) {
  if (version && *version < 1) {
    return absl::InvalidArgumentError(
        absl::StrFormat("map '%s': version must be >= 1 (got %d)", map_id, *version));
  }
  return absl::OkStatus();
}

// The held versions of `map_id`, newest first.
template <typename Conn>
absl::StatusOr<std::vector<int64_t>> HeldVersions(Conn& c, std::string_view map_id) {
  LANERCNN_ASSIGN_OR_RETURN(stmt, c->Get(
      "SELECT version FROM maps WHERE map_id = ?1 ORDER BY version DESC"));
  stmt->Bind(1, map_id);
  std::vector<int64_t> versions;
  while (true) {
    LANERCNN_ASSIGN_OR_RETURN(row, stmt->Step());
    if (!row) break;
    versions.push_back(stmt->Int(0));
  }
  return versions;
}

// map_key and MapInfo of `map_id` at `version` (unset: the latest held),
// NotFound when not held (the message says which versions are).
template <typename Conn>
absl::StatusOr<std::pair<int64_t, MapInfo>> FindMap(Conn& c, std::string_view map_id,
                                                    std::optional<int64_t> version) {
  Statement* stmt = nullptr;
  if (version) {
    LANERCNN_ASSIGN_OR_RETURN(pinned, c->Get(
        LANERCNN_SELECT_MAP_COLUMNS " WHERE map_id = ?1 AND version = ?2"));
    pinned->Bind(2, *version);
    stmt = pinned;
  } else {
    LANERCNN_ASSIGN_OR_RETURN(latest, c->Get(
        LANERCNN_SELECT_MAP_COLUMNS " WHERE map_id = ?1 ORDER BY version DESC LIMIT 1"));
    stmt = latest;
  }
  stmt->Bind(1, map_id);
  LANERCNN_ASSIGN_OR_RETURN(row, stmt->Step());
  if (row) return std::make_pair(stmt->Int(0), ReadMapInfo(*stmt));
  LANERCNN_ASSIGN_OR_RETURN(held, HeldVersions(c, map_id));
  if (held.empty()) return absl::NotFoundError(absl::StrFormat("no map with id '%s'", map_id));
  return absl::NotFoundError(absl::StrFormat("map '%s' has no version %d (it holds %s)", map_id,
                                             *version, absl::StrJoin(held, ", ")));
}

// Removes one stored version: its R*Tree entries by their map dimension, then
// its row (lanes, relations and segments cascade). Inside a write transaction.
template <typename Conn>
absl::Status DeleteMapRow(Conn& c, int64_t map_key) {
  LANERCNN_ASSIGN_OR_RETURN(del_rtree, c->Get(
      "DELETE FROM rtree_segments WHERE min_map >= ?1 AND max_map <= ?1"));
  del_rtree->Bind(1, static_cast<double>(map_key));
  LANERCNN_RETURN_IF_ERROR(del_rtree->Run());
  LANERCNN_ASSIGN_OR_RETURN(del_map, c->Get("DELETE FROM maps WHERE map_key = ?1"));
  del_map->Bind(1, map_key);
  return del_map->Run();
}

}  // namespace

absl::StatusOr<MapInfo> MapStore::Ingest(const IngestRequest& request, const LaneGraph& graph,
                                         const ProgressFn& progress,
                                         std::vector<int64_t>* pruned_versions) {
  const auto start = std::chrono::steady_clock::now();
  LANERCNN_RETURN_IF_ERROR(ValidateMapId(request.map_id));
  if (request.keep_versions < 0) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "map '%s': keep_versions must be >= 1, or 0 for the store's %d (got %d)", request.map_id,
        options_.keep_versions, request.keep_versions));
  }
  const int keep = request.keep_versions > 0 ? request.keep_versions : options_.keep_versions;
  LANERCNN_RETURN_IF_ERROR(ValidateLaneGraph(graph, request.source_name));
  LANERCNN_RETURN_IF_ERROR(RefuseReadOnly());
  if (progress) progress("segmenting", 0.0);
  const SegmentedLaneGraph segmented = SegmentLaneGraph(graph, request.segmentation);
  if (segmented.segments.size() >= (1ull << 31)) {
    return absl::ResourceExhaustedError("map has more than 2^31 segments");
  }
  Box2 bbox;
  bool empty = true;
  for (const Lane& lane : graph.lanes) {
    Extend(bbox, empty, lane.centerline);
    Extend(bbox, empty, lane.left_boundary);
    Extend(bbox, empty, lane.right_boundary);
  }

  LANERCNN_ASSIGN_OR_RETURN(c, Borrow());
  sqlite3* db = c->db();
  Transaction tx(db);
  LANERCNN_RETURN_IF_ERROR(tx.Begin(true));

  int64_t version = 1;
  {
    LANERCNN_ASSIGN_OR_RETURN(stmt, c->Get("SELECT last_version FROM map_versions WHERE map_id = ?1"));
    stmt->Bind(1, request.map_id);
    LANERCNN_ASSIGN_OR_RETURN(row, stmt->Step());
    if (row) version = stmt->Int(0) + 1;
  }
  {
    LANERCNN_ASSIGN_OR_RETURN(stmt, c->Get(
        "INSERT INTO map_versions(map_id, last_version) VALUES(?1, ?2) "
        "ON CONFLICT(map_id) DO UPDATE SET last_version = excluded.last_version"));
    stmt->Bind(1, request.map_id);
    stmt->Bind(2, version);
    LANERCNN_RETURN_IF_ERROR(stmt->Run());
  }

  MapInfo info;
  info.map_id = request.map_id;
  info.version = version;
  info.format = request.format;
  info.source_name = request.source_name;
  info.source_sha256 = request.source_sha256;
  info.frame = graph.frame;
  info.bbox = bbox;
  info.lane_count = static_cast<int64_t>(graph.lanes.size());
  info.segment_count = static_cast<int64_t>(segmented.segments.size());
  info.relation_count = static_cast<int64_t>(graph.relations.size());
  info.inferred_relation_count = graph.inferred_relation_count();
  info.warnings = graph.warnings;
  info.ingested_at = NowIso8601();

  int64_t map_key = 0;
  {
    LANERCNN_ASSIGN_OR_RETURN(stmt, c->Get(
        "INSERT INTO maps(map_id, version, format, source_name, source_sha256, frame_json, "
        "min_x, min_y, max_x, max_y, lane_count, segment_count, relation_count, "
        "inferred_relation_count, warnings_json, ingested_at, ingest_seconds) "
        "VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15, ?16, 0)"));
    stmt->Bind(1, info.map_id);
    stmt->Bind(2, info.version);
    stmt->Bind(3, MapFormatName(info.format));
    stmt->Bind(4, info.source_name);
    stmt->Bind(5, info.source_sha256);
    stmt->Bind(6, FrameToJson(info.frame).dump());
    stmt->Bind(7, bbox.min_x);
    stmt->Bind(8, bbox.min_y);
    stmt->Bind(9, bbox.max_x);
    stmt->Bind(10, bbox.max_y);
    stmt->Bind(11, info.lane_count);
    stmt->Bind(12, info.segment_count);
    stmt->Bind(13, info.relation_count);
    stmt->Bind(14, info.inferred_relation_count);
    stmt->Bind(15, nlohmann::json(info.warnings).dump());
    stmt->Bind(16, info.ingested_at);
    LANERCNN_RETURN_IF_ERROR(stmt->Run());
    map_key = sqlite3_last_insert_rowid(db);
  }
  if (map_key >= (1 << 24)) {
    // The R*Tree stores the map key as a 32-bit float, exact only below 2^24.
    return absl::ResourceExhaustedError("map store has used up its 2^24 map keys; vacuum it");
  }
  // The prune rule: keep the newest keep_versions held versions (the new one
  // counts), in this transaction, so a failed ingest prunes nothing.
  std::vector<int64_t> pruned;
  {
    LANERCNN_ASSIGN_OR_RETURN(stmt, c->Get(
        "SELECT map_key, version FROM maps WHERE map_id = ?1 ORDER BY version DESC "
        "LIMIT -1 OFFSET ?2"));
    stmt->Bind(1, request.map_id);
    stmt->Bind(2, static_cast<int64_t>(keep));
    std::vector<int64_t> keys;
    while (true) {
      LANERCNN_ASSIGN_OR_RETURN(row, stmt->Step());
      if (!row) break;
      keys.push_back(stmt->Int(0));
      pruned.push_back(stmt->Int(1));
    }
    stmt->Reset();
    for (int64_t key : keys) LANERCNN_RETURN_IF_ERROR(DeleteMapRow(c, key));
  }

  if (progress) progress("writing lanes", 0.1);
  {
    LANERCNN_ASSIGN_OR_RETURN(stmt, c->Get(
        "INSERT INTO lanes(lane_key, map_key, lane_index, source_id, turn, is_intersection, "
        "traffic_control, lane_type, speed_limit_mps, centerline, left_boundary, right_boundary, "
        "first_segment, segment_count) "
        "VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14)"));
    for (size_t i = 0; i < graph.lanes.size(); ++i) {
      const Lane& lane = graph.lanes[i];
      stmt->Reset();
      stmt->Bind(1, Key(map_key, static_cast<int64_t>(i)));
      stmt->Bind(2, map_key);
      stmt->Bind(3, static_cast<int64_t>(i));
      stmt->Bind(4, lane.source_id);
      stmt->Bind(5, static_cast<int>(lane.attributes.turn));
      stmt->Bind(6, lane.attributes.is_intersection ? 1 : 0);
      stmt->Bind(7, static_cast<int>(lane.attributes.traffic_control));
      stmt->Bind(8, static_cast<int>(lane.attributes.lane_type));
      if (lane.attributes.speed_limit_mps) {
        stmt->Bind(9, *lane.attributes.speed_limit_mps);
      } else {
        stmt->BindNull(9);
      }
      const std::string center = PackPolyline(lane.centerline);
      stmt->BindBlob(10, center.data(), center.size());
      if (lane.left_boundary.empty()) {
        stmt->BindNull(11);
      } else {
        const std::string b = PackPolyline(lane.left_boundary);
        stmt->BindBlob(11, b.data(), b.size());
      }
      if (lane.right_boundary.empty()) {
        stmt->BindNull(12);
      } else {
        const std::string b = PackPolyline(lane.right_boundary);
        stmt->BindBlob(12, b.data(), b.size());
      }
      stmt->Bind(13, static_cast<int64_t>(segmented.lane_first_segment[i]));
      stmt->Bind(14, static_cast<int64_t>(segmented.segment_count(static_cast<int32_t>(i))));
      LANERCNN_RETURN_IF_ERROR(stmt->Run());
    }
  }
  {
    LANERCNN_ASSIGN_OR_RETURN(stmt, c->Get(
        "INSERT OR IGNORE INTO lane_relations(map_key, from_lane, type, to_lane, same_direction, "
        "inferred) VALUES(?1, ?2, ?3, ?4, ?5, ?6)"));
    for (const LaneRelation& r : graph.relations) {
      stmt->Reset();
      stmt->Bind(1, map_key);
      stmt->Bind(2, static_cast<int64_t>(r.from));
      stmt->Bind(3, static_cast<int>(r.type));
      stmt->Bind(4, static_cast<int64_t>(r.to));
      stmt->Bind(5, r.same_direction ? 1 : 0);
      stmt->Bind(6, r.inferred ? 1 : 0);
      LANERCNN_RETURN_IF_ERROR(stmt->Run());
    }
  }
  if (progress) progress("writing segments", 0.3);
  {
    LANERCNN_ASSIGN_OR_RETURN(seg_stmt, c->Get(
        "INSERT INTO segments(segment_key, map_key, lane_index, index_in_lane, x0, y0, x1, y1, "
        "left_node, right_node) VALUES(?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10)"));
    LANERCNN_ASSIGN_OR_RETURN(rtree_stmt, c->Get(
        "INSERT INTO rtree_segments(id, min_map, max_map, min_x, max_x, min_y, max_y) "
        "VALUES(?1, ?2, ?2, ?3, ?4, ?5, ?6)"));
    const size_t n = segmented.segments.size();
    for (size_t i = 0; i < n; ++i) {
      const Segment& s = segmented.segments[i];
      const int64_t key = Key(map_key, static_cast<int64_t>(i));
      seg_stmt->Reset();
      seg_stmt->Bind(1, key);
      seg_stmt->Bind(2, map_key);
      seg_stmt->Bind(3, static_cast<int64_t>(s.lane));
      seg_stmt->Bind(4, static_cast<int64_t>(s.index_in_lane));
      seg_stmt->Bind(5, s.start.x);
      seg_stmt->Bind(6, s.start.y);
      seg_stmt->Bind(7, s.end.x);
      seg_stmt->Bind(8, s.end.y);
      if (s.left >= 0) seg_stmt->Bind(9, static_cast<int64_t>(s.left)); else seg_stmt->BindNull(9);
      if (s.right >= 0) seg_stmt->Bind(10, static_cast<int64_t>(s.right)); else seg_stmt->BindNull(10);
      LANERCNN_RETURN_IF_ERROR(seg_stmt->Run());
      rtree_stmt->Reset();
      rtree_stmt->Bind(1, key);
      rtree_stmt->Bind(2, static_cast<double>(map_key));
      rtree_stmt->Bind(3, std::min(s.start.x, s.end.x));
      rtree_stmt->Bind(4, std::max(s.start.x, s.end.x));
      rtree_stmt->Bind(5, std::min(s.start.y, s.end.y));
      rtree_stmt->Bind(6, std::max(s.start.y, s.end.y));
      LANERCNN_RETURN_IF_ERROR(rtree_stmt->Run());
      if (progress && (i & 0x3fff) == 0) progress("writing segments", 0.3 + 0.7 * i / n);
    }
  }
  info.ingest_seconds =
      request.parse_seconds +
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  {
    LANERCNN_ASSIGN_OR_RETURN(stmt, c->Get("UPDATE maps SET ingest_seconds = ?1 WHERE map_key = ?2"));
    stmt->Bind(1, info.ingest_seconds);
    stmt->Bind(2, map_key);
    LANERCNN_RETURN_IF_ERROR(stmt->Run());
  }
  LANERCNN_RETURN_IF_ERROR(tx.Commit());
  if (pruned_versions) *pruned_versions = std::move(pruned);
  if (progress) progress("done", 1.0);
  return info;
}

absl::StatusOr<std::vector<MapInfo>> MapStore::ListMaps() {
  LANERCNN_ASSIGN_OR_RETURN(c, Borrow());
  LANERCNN_ASSIGN_OR_RETURN(stmt, c->Get(
      LANERCNN_SELECT_MAP_COLUMNS " AS m WHERE version = "
      "(SELECT max(version) FROM maps WHERE map_id = m.map_id) ORDER BY map_id"));
  std::vector<MapInfo> maps;
  while (true) {
    LANERCNN_ASSIGN_OR_RETURN(row, stmt->Step());
    if (!row) break;
    maps.push_back(ReadMapInfo(*stmt));
  }
  return maps;
}

absl::StatusOr<std::vector<MapInfo>> MapStore::ListMapVersions(std::string_view map_id) {
  LANERCNN_RETURN_IF_ERROR(ValidateMapId(map_id));
  LANERCNN_ASSIGN_OR_RETURN(c, Borrow());
  LANERCNN_ASSIGN_OR_RETURN(stmt, c->Get(
      LANERCNN_SELECT_MAP_COLUMNS " WHERE map_id = ?1 ORDER BY version DESC"));
  stmt->Bind(1, map_id);
  std::vector<MapInfo> versions;
  while (true) {
    LANERCNN_ASSIGN_OR_RETURN(row, stmt->Step());
    if (!row) break;
    versions.push_back(ReadMapInfo(*stmt));
  }
  if (versions.empty()) return absl::NotFoundError(absl::StrFormat("no map with id '%s'", map_id));
  return versions;
}

#undef LANERCNN_SELECT_MAP_COLUMNS

absl::StatusOr<MapInfo> MapStore::GetMap(std::string_view map_id, std::optional<int64_t> version) {
  LANERCNN_RETURN_IF_ERROR(ValidateMapId(map_id));
  LANERCNN_RETURN_IF_ERROR(CheckVersion(map_id, version));
  LANERCNN_ASSIGN_OR_RETURN(c, Borrow());
  Transaction tx(c->db());  // The row and, when missing, the held versions: one snapshot.
  LANERCNN_RETURN_IF_ERROR(tx.Begin(false));
  LANERCNN_ASSIGN_OR_RETURN(found, FindMap(c, map_id, version));
  LANERCNN_RETURN_IF_ERROR(tx.Commit());
  return found.second;
}

absl::Status MapStore::DeleteMap(std::string_view map_id) {
  LANERCNN_RETURN_IF_ERROR(ValidateMapId(map_id));
  LANERCNN_RETURN_IF_ERROR(RefuseReadOnly());
  LANERCNN_ASSIGN_OR_RETURN(c, Borrow());
  Transaction tx(c->db());
  LANERCNN_RETURN_IF_ERROR(tx.Begin(true));
  std::vector<int64_t> keys;
  {
    LANERCNN_ASSIGN_OR_RETURN(stmt, c->Get("SELECT map_key FROM maps WHERE map_id = ?1"));
    stmt->Bind(1, map_id);
    while (true) {
      LANERCNN_ASSIGN_OR_RETURN(row, stmt->Step());
      if (!row) break;
      keys.push_back(stmt->Int(0));
    }
    stmt->Reset();
  }
  if (keys.empty()) return absl::NotFoundError(absl::StrFormat("no map with id '%s'", map_id));
  for (int64_t key : keys) LANERCNN_RETURN_IF_ERROR(DeleteMapRow(c, key));
  return tx.Commit();
}

absl::Status MapStore::DeleteMapVersion(std::string_view map_id, int64_t version) {
  LANERCNN_RETURN_IF_ERROR(ValidateMapId(map_id));
  LANERCNN_RETURN_IF_ERROR(CheckVersion(map_id, version));
  LANERCNN_RETURN_IF_ERROR(RefuseReadOnly());
  LANERCNN_ASSIGN_OR_RETURN(c, Borrow());
  Transaction tx(c->db());
  LANERCNN_RETURN_IF_ERROR(tx.Begin(true));
  LANERCNN_ASSIGN_OR_RETURN(found, FindMap(c, map_id, version));
  LANERCNN_RETURN_IF_ERROR(DeleteMapRow(c, found.first));
  return tx.Commit();
}

absl::StatusOr<LaneGraph> MapStore::LoadLaneGraph(std::string_view map_id,
                                                  std::optional<int64_t> version) {
  LANERCNN_RETURN_IF_ERROR(ValidateMapId(map_id));
  LANERCNN_RETURN_IF_ERROR(CheckVersion(map_id, version));
  LANERCNN_ASSIGN_OR_RETURN(c, Borrow());
  Transaction tx(c->db());
  LANERCNN_RETURN_IF_ERROR(tx.Begin(false));
  LANERCNN_ASSIGN_OR_RETURN(found, FindMap(c, map_id, version));
  LaneGraph graph;
  graph.frame = found.second.frame;
  graph.warnings = found.second.warnings;
  {
    LANERCNN_ASSIGN_OR_RETURN(stmt, c->Get(
        "SELECT lane_index, source_id, turn, is_intersection, traffic_control, lane_type, "
        "speed_limit_mps, centerline, left_boundary, right_boundary FROM lanes "
        "WHERE map_key = ?1 ORDER BY lane_index"));
    stmt->Bind(1, found.first);
    while (true) {
      LANERCNN_ASSIGN_OR_RETURN(row, stmt->Step());
      if (!row) break;
      Lane lane;
      lane.source_id = stmt->Text(1);
      lane.attributes = ReadLaneAttributes(*stmt, 2);
      lane.centerline = UnpackPolyline(stmt->Blob(7));
      lane.left_boundary = UnpackPolyline(stmt->Blob(8));
      lane.right_boundary = UnpackPolyline(stmt->Blob(9));
      graph.lanes.push_back(std::move(lane));
    }
  }
  {
    LANERCNN_ASSIGN_OR_RETURN(stmt, c->Get(
        "SELECT from_lane, type, to_lane, same_direction, inferred FROM lane_relations "
        "WHERE map_key = ?1 ORDER BY from_lane, type, to_lane"));
    stmt->Bind(1, found.first);
    while (true) {
      LANERCNN_ASSIGN_OR_RETURN(row, stmt->Step());
      if (!row) break;
      LaneRelation r;
      r.from = static_cast<int32_t>(stmt->Int(0));
      r.type = static_cast<LaneRelationType>(stmt->Int(1));
      r.to = static_cast<int32_t>(stmt->Int(2));
      r.same_direction = stmt->Int(3) != 0;
      r.inferred = stmt->Int(4) != 0;
      graph.relations.push_back(r);
    }
  }
  LANERCNN_RETURN_IF_ERROR(tx.Commit());
  return graph;
}

namespace {

bool SegmentIntersectsBox(Point2 a, Point2 b, const Box2& box) {
  return std::min(a.x, b.x) <= box.max_x && std::max(a.x, b.x) >= box.min_x &&
         std::min(a.y, b.y) <= box.max_y && std::max(a.y, b.y) >= box.min_y;
}

absl::Status CheckBox(const Box2& box) {
  for (double v : {box.min_x, box.min_y, box.max_x, box.max_y}) {
    if (!std::isfinite(v)) return absl::InvalidArgumentError("query box has a non-finite bound");
  }
  if (box.min_x > box.max_x || box.min_y > box.max_y) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "query box is inverted (min %g,%g max %g,%g)", box.min_x, box.min_y, box.max_x,
        box.max_y));
  }
  return absl::OkStatus();
}

constexpr char kRegionQuery[] =
    "SELECT s.segment_key, s.lane_index, s.index_in_lane, s.x0, s.y0, s.x1, s.y1, s.left_node, "
    "s.right_node FROM rtree_segments r JOIN segments s ON s.segment_key = r.id "
    "WHERE r.min_map >= ?1 AND r.max_map <= ?1 AND r.max_x >= ?2 AND r.min_x <= ?3 "
    "AND r.max_y >= ?4 AND r.min_y <= ?5";

}  // namespace

absl::StatusOr<std::vector<StoredSegment>> MapStore::QuerySegments(
    std::string_view map_id, const Box2& box, std::optional<int64_t> version) {
  LANERCNN_RETURN_IF_ERROR(ValidateMapId(map_id));
  LANERCNN_RETURN_IF_ERROR(CheckVersion(map_id, version));
  LANERCNN_RETURN_IF_ERROR(CheckBox(box));
  LANERCNN_ASSIGN_OR_RETURN(c, Borrow());
  Transaction tx(c->db());
  LANERCNN_RETURN_IF_ERROR(tx.Begin(false));
  LANERCNN_ASSIGN_OR_RETURN(found, FindMap(c, map_id, version));
  std::vector<StoredSegment> out;
  {
    LANERCNN_ASSIGN_OR_RETURN(stmt, c->Get(kRegionQuery));
    stmt->Bind(1, static_cast<double>(found.first));
    stmt->Bind(2, box.min_x);
    stmt->Bind(3, box.max_x);
    stmt->Bind(4, box.min_y);
    stmt->Bind(5, box.max_y);
    while (true) {
      LANERCNN_ASSIGN_OR_RETURN(row, stmt->Step());
      if (!row) break;
      StoredSegment s;
      s.map_index = static_cast<int32_t>(stmt->Int(0) & 0xffffffff);
      s.lane_index = static_cast<int32_t>(stmt->Int(1));
      s.index_in_lane = static_cast<int32_t>(stmt->Int(2));
      s.start = {stmt->Double(3), stmt->Double(4)};
      s.end = {stmt->Double(5), stmt->Double(6)};
      if (SegmentIntersectsBox(s.start, s.end, box)) out.push_back(std::move(s));
    }
  }
  LANERCNN_ASSIGN_OR_RETURN(lane_stmt, c->Get("SELECT source_id FROM lanes WHERE lane_key = ?1"));
  std::unordered_map<int32_t, std::string> names;
  for (StoredSegment& s : out) {
    auto it = names.find(s.lane_index);
    if (it == names.end()) {
      lane_stmt->Reset();
      lane_stmt->Bind(1, Key(found.first, s.lane_index));
      LANERCNN_ASSIGN_OR_RETURN(row, lane_stmt->Step());
      it = names.emplace(s.lane_index, row ? lane_stmt->Text(0) : std::string()).first;
    }
    s.lane_source_id = it->second;
  }
  std::sort(out.begin(), out.end(),
            [](const StoredSegment& a, const StoredSegment& b) { return a.map_index < b.map_index; });
  LANERCNN_RETURN_IF_ERROR(tx.Commit());
  return out;
}

absl::StatusOr<RegionGraph> MapStore::LoadRegion(std::string_view map_id, const Box2& box,
                                                 const RegionOptions& options,
                                                 std::optional<int64_t> version) {
  LANERCNN_RETURN_IF_ERROR(ValidateMapId(map_id));
  LANERCNN_RETURN_IF_ERROR(CheckVersion(map_id, version));
  LANERCNN_RETURN_IF_ERROR(CheckBox(box));
  LANERCNN_ASSIGN_OR_RETURN(c, Borrow());
  Transaction tx(c->db());
  LANERCNN_RETURN_IF_ERROR(tx.Begin(false));
  LANERCNN_ASSIGN_OR_RETURN(found, FindMap(c, map_id, version));
  const int64_t map_key = found.first;

  RegionData data;
  data.map_id = std::string(map_id);
  data.map_version = found.second.version;
  std::unordered_map<int32_t, int32_t> lane_slot;  // map lane index -> RegionData::lanes index
  std::vector<int32_t> lane_order;                 // map lane indices in first-seen order
  auto add_segment = [&](const Statement& s) {
    RegionSegment seg;
    seg.map_index = static_cast<int32_t>(s.Int(0) & 0xffffffff);
    const auto lane_index = static_cast<int32_t>(s.Int(1));
    seg.index_in_lane = static_cast<int32_t>(s.Int(2));
    seg.start = {s.Double(3), s.Double(4)};
    seg.end = {s.Double(5), s.Double(6)};
    auto [it, inserted] = lane_slot.emplace(lane_index, static_cast<int32_t>(lane_order.size()));
    if (inserted) lane_order.push_back(lane_index);
    seg.lane = it->second;
    seg.center = {0.5 * (seg.start.x + seg.end.x), 0.5 * (seg.start.y + seg.end.y)};
    seg.heading = std::atan2(seg.end.y - seg.start.y, seg.end.x - seg.start.x);
    seg.length = std::hypot(seg.end.x - seg.start.x, seg.end.y - seg.start.y);
    data.segments.push_back(seg);
    data.segment_left.push_back(s.IsNull(7) ? -1 : static_cast<int32_t>(s.Int(7)));
    data.segment_right.push_back(s.IsNull(8) ? -1 : static_cast<int32_t>(s.Int(8)));
  };
  {
    LANERCNN_ASSIGN_OR_RETURN(stmt, c->Get(kRegionQuery));
    stmt->Bind(1, static_cast<double>(map_key));
    stmt->Bind(2, box.min_x);
    stmt->Bind(3, box.max_x);
    stmt->Bind(4, box.min_y);
    stmt->Bind(5, box.max_y);
    while (true) {
      LANERCNN_ASSIGN_OR_RETURN(row, stmt->Step());
      if (!row) break;
      // The R*Tree rounds boxes outward to float32: refine exactly.
      const Point2 a{stmt->Double(3), stmt->Double(4)};
      const Point2 b{stmt->Double(5), stmt->Double(6)};
      if (SegmentIntersectsBox(a, b, box)) add_segment(*stmt);
    }
  }
  LANERCNN_ASSIGN_OR_RETURN(lane_stmt, c->Get(
      "SELECT source_id, turn, is_intersection, traffic_control, lane_type, speed_limit_mps, "
      "first_segment, segment_count FROM lanes WHERE lane_key = ?1"));
  data.lanes.resize(lane_order.size());
  std::vector<std::pair<int32_t, int32_t>> lane_ranges(lane_order.size());
  for (size_t i = 0; i < lane_order.size(); ++i) {
    lane_stmt->Reset();
    lane_stmt->Bind(1, Key(map_key, lane_order[i]));
    LANERCNN_ASSIGN_OR_RETURN(row, lane_stmt->Step());
    if (!row) {
      return absl::DataLossError(absl::StrFormat(
          "map '%s': segment refers to missing lane %d", map_id, lane_order[i]));
    }
    RegionLane& lane = data.lanes[i];
    lane.map_index = lane_order[i];
    lane.source_id = lane_stmt->Text(0);
    lane.attributes = ReadLaneAttributes(*lane_stmt, 1);
    lane.map_segment_count = static_cast<int32_t>(lane_stmt->Int(7));
    lane_ranges[i] = {static_cast<int32_t>(lane_stmt->Int(6)), lane.map_segment_count};
  }
  if (options.whole_lanes) {
    std::vector<int32_t> have;
    have.reserve(data.segments.size());
    for (const RegionSegment& s : data.segments) have.push_back(s.map_index);
    std::sort(have.begin(), have.end());
    LANERCNN_ASSIGN_OR_RETURN(range_stmt, c->Get(
        "SELECT segment_key, lane_index, index_in_lane, x0, y0, x1, y1, left_node, right_node "
        "FROM segments WHERE segment_key BETWEEN ?1 AND ?2"));
    for (const auto& [first, count] : lane_ranges) {
      range_stmt->Reset();
      range_stmt->Bind(1, Key(map_key, first));
      range_stmt->Bind(2, Key(map_key, first + count - 1));
      while (true) {
        LANERCNN_ASSIGN_OR_RETURN(row, range_stmt->Step());
        if (!row) break;
        const auto idx = static_cast<int32_t>(range_stmt->Int(0) & 0xffffffff);
        if (!std::binary_search(have.begin(), have.end(), idx)) add_segment(*range_stmt);
      }
    }
  }
  {
    LANERCNN_ASSIGN_OR_RETURN(stmt, c->Get(
        "SELECT type, to_lane, same_direction, inferred FROM lane_relations "
        "WHERE map_key = ?1 AND from_lane = ?2"));
    for (int32_t lane_index : lane_order) {
      stmt->Reset();
      stmt->Bind(1, map_key);
      stmt->Bind(2, static_cast<int64_t>(lane_index));
      while (true) {
        LANERCNN_ASSIGN_OR_RETURN(row, stmt->Step());
        if (!row) break;
        const auto to = static_cast<int32_t>(stmt->Int(1));
        if (!lane_slot.contains(to)) continue;
        LaneRelation r;
        r.from = lane_index;
        r.type = static_cast<LaneRelationType>(stmt->Int(0));
        r.to = to;
        r.same_direction = stmt->Int(2) != 0;
        r.inferred = stmt->Int(3) != 0;
        data.lane_relations.push_back(r);
      }
    }
  }
  LANERCNN_RETURN_IF_ERROR(tx.Commit());
  // Deterministic node order whatever order the R*Tree returned rows in.
  RegionData sorted;
  std::vector<size_t> order(data.segments.size());
  std::iota(order.begin(), order.end(), 0);
  sorted.segments.reserve(order.size());
  sorted.segment_left.reserve(order.size());
  sorted.segment_right.reserve(order.size());
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return data.segments[a].map_index < data.segments[b].map_index;
  });
  sorted.map_id = std::move(data.map_id);
  sorted.map_version = data.map_version;
  sorted.lane_relations = std::move(data.lane_relations);
  // Lanes ordered by map index too, so region indices do not depend on R*Tree order.
  std::vector<size_t> lane_perm(data.lanes.size());
  std::iota(lane_perm.begin(), lane_perm.end(), 0);
  std::sort(lane_perm.begin(), lane_perm.end(), [&](size_t a, size_t b) {
    return data.lanes[a].map_index < data.lanes[b].map_index;
  });
  std::vector<int32_t> lane_new_index(data.lanes.size());
  for (size_t i = 0; i < lane_perm.size(); ++i) {
    lane_new_index[lane_perm[i]] = static_cast<int32_t>(i);
    sorted.lanes.push_back(std::move(data.lanes[lane_perm[i]]));
  }
  for (size_t i : order) {
    RegionSegment s = data.segments[i];
    s.lane = lane_new_index[s.lane];
    sorted.segments.push_back(s);
    sorted.segment_left.push_back(data.segment_left[i]);
    sorted.segment_right.push_back(data.segment_right[i]);
  }
  return RegionGraph(std::move(sorted));
}

absl::StatusOr<ValidationReport> MapStore::ValidateMap(std::string_view map_id,
                                                       std::optional<int64_t> version) {
  // Resolved once: the later reads name this version, so a concurrent ingest
  // cannot make them check two different versions against each other.
  LANERCNN_ASSIGN_OR_RETURN(info, GetMap(map_id, version));
  LANERCNN_ASSIGN_OR_RETURN(graph, LoadLaneGraph(map_id, info.version));
  ValidationReport report;
  report.map_version = info.version;
  const auto n = static_cast<int32_t>(graph.lanes.size());
  if (n != info.lane_count) {
    report.errors.push_back(absl::StrFormat("map row says %d lanes, %d stored", info.lane_count, n));
  }
  for (const Lane& lane : graph.lanes) {
    if (lane.centerline.size() < 2 || PolylineLength(lane.centerline) < 1e-3) {
      report.errors.push_back(absl::StrFormat("lane %s has zero length", lane.source_id));
    }
  }
  std::vector<int32_t> parent(n);
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int32_t x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  std::vector<int> degree(n, 0), succ(n, 0), pred(n, 0);
  for (const LaneRelation& r : graph.relations) {
    if (r.from < 0 || r.from >= n || r.to < 0 || r.to >= n) {
      report.errors.push_back(absl::StrFormat("dangling %s relation %d -> %d",
                                              LaneRelationTypeName(r.type), r.from, r.to));
      continue;
    }
    if (r.from == r.to) {
      report.warnings.push_back(absl::StrFormat("lane %s is its own %s",
                                                graph.lanes[r.from].source_id,
                                                LaneRelationTypeName(r.type)));
    }
    parent[find(r.from)] = find(r.to);
    ++degree[r.from];
    ++degree[r.to];
    if (r.type == LaneRelationType::kSuccessor) {
      ++succ[r.from];
      ++pred[r.to];
    }
  }
  for (int32_t i = 0; i < n; ++i) {
    if (find(i) == i) ++report.connected_components;
    if (degree[i] == 0) ++report.isolated_lanes;
    if (succ[i] == 0) ++report.lanes_without_successor;
    if (pred[i] == 0) ++report.lanes_without_predecessor;
  }
  if (report.connected_components > 1) {
    report.warnings.push_back(absl::StrFormat(
        "the lane graph has %d disconnected parts (%d isolated lanes)",
        report.connected_components, report.isolated_lanes));
  }
  // Stored segments must match what segmentation of the stored lanes yields.
  LANERCNN_ASSIGN_OR_RETURN(c, Borrow());
  Transaction tx(c->db());
  LANERCNN_RETURN_IF_ERROR(tx.Begin(false));
  LANERCNN_ASSIGN_OR_RETURN(found, FindMap(c, map_id, info.version));
  LANERCNN_ASSIGN_OR_RETURN(count_stmt, c->Get("SELECT count(*) FROM segments WHERE map_key = ?1"));
  count_stmt->Bind(1, found.first);
  LANERCNN_ASSIGN_OR_RETURN(row, count_stmt->Step());
  const int64_t stored = row ? count_stmt->Int(0) : 0;
  if (stored != info.segment_count) {
    report.errors.push_back(
        absl::StrFormat("map row says %d segments, %d stored", info.segment_count, stored));
  }
  LANERCNN_ASSIGN_OR_RETURN(rtree_stmt, c->Get(
      "SELECT count(*) FROM rtree_segments WHERE min_map >= ?1 AND max_map <= ?1"));
  rtree_stmt->Bind(1, static_cast<double>(found.first));
  LANERCNN_ASSIGN_OR_RETURN(rrow, rtree_stmt->Step());
  const int64_t indexed = rrow ? rtree_stmt->Int(0) : 0;
  if (indexed != stored) {
    report.errors.push_back(
        absl::StrFormat("%d segments stored but %d in the spatial index", stored, indexed));
  }
  LANERCNN_RETURN_IF_ERROR(tx.Commit());
  return report;
}

absl::StatusOr<IntegrityReport> MapStore::CheckIntegrity() {
  LANERCNN_ASSIGN_OR_RETURN(c, Borrow());
  IntegrityReport report;
  Transaction tx(c->db());
  LANERCNN_RETURN_IF_ERROR(tx.Begin(false));
  {
    LANERCNN_ASSIGN_OR_RETURN(stmt, c->Get("PRAGMA integrity_check"));
    while (true) {
      LANERCNN_ASSIGN_OR_RETURN(row, stmt->Step());
      if (!row) break;
      if (stmt->Text(0) != "ok") report.problems.push_back("integrity_check: " + stmt->Text(0));
    }
  }
  {
    LANERCNN_ASSIGN_OR_RETURN(stmt, c->Get("PRAGMA foreign_key_check"));
    while (true) {
      LANERCNN_ASSIGN_OR_RETURN(row, stmt->Step());
      if (!row) break;
      report.problems.push_back(absl::StrFormat("foreign_key_check: %s row %d -> %s",
                                                stmt->Text(0), stmt->Int(1), stmt->Text(2)));
    }
  }
  {
    LANERCNN_ASSIGN_OR_RETURN(stmt, c->Get("SELECT rtreecheck('rtree_segments')"));
    LANERCNN_ASSIGN_OR_RETURN(row, stmt->Step());
    if (row && stmt->Text(0) != "ok") report.problems.push_back("rtreecheck: " + stmt->Text(0));
  }
  {
    LANERCNN_ASSIGN_OR_RETURN(stmt, c->Get(
        "SELECT (SELECT count(*) FROM segments), (SELECT count(*) FROM rtree_segments), "
        "(SELECT coalesce(sum(segment_count), 0) FROM maps), "
        "(SELECT count(*) FROM lanes), (SELECT coalesce(sum(lane_count), 0) FROM maps)"));
    LANERCNN_ASSIGN_OR_RETURN(row, stmt->Step());
    if (row) {
      if (stmt->Int(0) != stmt->Int(1)) {
        report.problems.push_back(absl::StrFormat("%d segments but %d spatial index entries",
                                                  stmt->Int(0), stmt->Int(1)));
      }
      if (stmt->Int(0) != stmt->Int(2)) {
        report.problems.push_back(absl::StrFormat("%d segments but maps count %d", stmt->Int(0),
                                                  stmt->Int(2)));
      }
      if (stmt->Int(3) != stmt->Int(4)) {
        report.problems.push_back(
            absl::StrFormat("%d lanes but maps count %d", stmt->Int(3), stmt->Int(4)));
      }
    }
  }
  {
    // Versions are issued from map_versions; a held version above its id's
    // last issued one (or an id missing there) would let a later ingest
    // reuse a (map_id, version) pair.
    LANERCNN_ASSIGN_OR_RETURN(stmt, c->Get(
        "SELECT m.map_id, m.version, v.last_version FROM maps m "
        "LEFT JOIN map_versions v ON v.map_id = m.map_id "
        "WHERE v.last_version IS NULL OR m.version > v.last_version OR m.version < 1 "
        "ORDER BY m.map_id, m.version"));
    while (true) {
      LANERCNN_ASSIGN_OR_RETURN(row, stmt->Step());
      if (!row) break;
      report.problems.push_back(
          stmt->IsNull(2)
              ? absl::StrFormat("map '%s' version %d has no entry in map_versions",
                                stmt->Text(0), stmt->Int(1))
              : absl::StrFormat("map '%s' version %d is above its last issued version %d",
                                stmt->Text(0), stmt->Int(1), stmt->Int(2)));
    }
  }
  LANERCNN_RETURN_IF_ERROR(tx.Commit());
  return report;
}

}  // namespace lanercnn::mapdb
