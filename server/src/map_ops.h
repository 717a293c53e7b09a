// MapOps: what MapService does, independent of gRPC — listing, metadata,
// deletion, lane queries and the IngestMap upload — on the server's map
// store, with the API's validation, paging and error model.
//
// Versions: the store holds the newest keep_map_versions versions of each id.
// Reads take an optional version (unset: the latest) and answer a version that
// is not held with FAILED_PRECONDITION + ERROR_REASON_MAP_VERSION_UNAVAILABLE
// (MapCatalog::VersionUnavailable, naming the held versions). An ingest drops
// only the pruned versions from the caches, so requests pinned to the versions
// still held keep their cached regions and lanes.
//
// Writes (ingest, delete) are serialised by one mutex, so the optimistic
// concurrency checks (expected_version) and the write are atomic with
// respect to this server's other writes. (Another process writing the same
// store file, e.g. lanercnn-map, is not covered: run one writer.)
//
// Ingest uses the same code path as `lanercnn-map ingest`
// (mapdb::DetectMapFormat, ImportMap, Sha256Hex, MapStore::Ingest); the
// upload is bounded by max_map_bytes before and after gunzip, and a gzip
// upload is inflated as it arrives with a bound on the compression ratio.
#ifndef LANERCNN_SERVER_SRC_MAP_OPS_H_
#define LANERCNN_SERVER_SRC_MAP_OPS_H_

#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>

#include "lanercnn/base/gzip.h"
#include "lanercnn/mapdb/map_store.h"
#include "config.h"
#include "errors.h"
#include "lane_index.h"
#include "map_catalog.h"
#include "region_cache.h"
#include "lanercnn/v1/map_service.pb.h"

namespace lanercnn::server {

class MapOps {
 public:
  MapOps(mapdb::MapStore& store, MapCatalog& catalog, RegionCache& regions, LaneIndexCache& lanes,
         const ServerLimits& limits);

  RpcError List(const v1::ListMapsRequest& request, v1::ListMapsResponse& response);
  RpcError ListVersions(const v1::ListMapVersionsRequest& request,
                        v1::ListMapVersionsResponse& response);
  RpcError Get(const v1::GetMapRequest& request, v1::MapInfo& response);
  RpcError Delete(const v1::DeleteMapRequest& request, v1::DeleteMapResponse& response);
  RpcError Query(const v1::QueryLanesRequest& request, v1::QueryLanesResponse& response);

  // Every stored map (for ServerStatus), ordered by id, at most `limit`
  // (without total lane lengths, which would load every lane graph).
  RpcError All(int limit, std::vector<v1::MapInfo>& maps, int64_t& count);

  // One IngestMap stream. Feed every message to Add (an error ends the
  // stream), then Commit after the client half-closed.
  class Upload {
   public:
    explicit Upload(MapOps& ops);
    RpcError Add(const v1::IngestMapRequest& message);
    // `abandoned` is asked right before the commit (cancellation, deadline).
    RpcError Commit(const std::function<RpcError()>& abandoned, v1::IngestMapResponse& response);

   private:
    // Inflates what arrived since the last call when the upload is gzip, so
    // that a bomb is refused while it arrives (base::GzipInflater's ratio
    // bound), not after it filled max_map_bytes of memory.
    RpcError InflateArrived(bool at_end);

    MapOps& ops_;
    std::chrono::steady_clock::time_point started_;
    bool have_header_ = false;
    v1::IngestMapHeader header_;
    std::string bytes_;  // As uploaded (its size and SHA-256 are checked).
    int64_t messages_ = 0;
    bool plain_ = false;  // Known not to be gzip.
    std::unique_ptr<base::GzipInflater> inflater_;
    size_t inflated_upto_ = 0;  // bytes_ fed to the inflater so far.
    std::string inflated_;
  };

 private:
  RpcError CheckMapId(const std::string& map_id, const char* field) const;
  double TotalLength(const std::string& map_id, int64_t version);

  mapdb::MapStore& store_;
  MapCatalog& catalog_;
  RegionCache& regions_;
  LaneIndexCache& lanes_;
  const ServerLimits& limits_;
  std::mutex write_mutex_;
  // Total centreline length per (map id, version): computed once, from the
  // lane index, then remembered (a double per version ever seen).
  std::mutex length_mutex_;
  std::map<std::pair<std::string, int64_t>, double> lengths_;
};

// A QueryLanes page is at most this many bytes (as well as max_results lanes).
inline constexpr size_t kMaxQueryPageBytes = size_t{4} << 20;

// Thins `lane`'s polylines to every k-th point (k = 2, 4, 8, ...; first and
// last kept) until its encoding is at most `max_bytes`, and marks it
// simplified; a lane that fits is left as it is.
void ThinToFit(v1::Lane& lane, size_t max_bytes);

}  // namespace lanercnn::server

#endif  // LANERCNN_SERVER_SRC_MAP_OPS_H_
