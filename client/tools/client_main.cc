// lanercnn-client: the example client of the LaneRCNN server (docs/client.md).
//
//   lanercnn-client predict SCENE [--format table|json|geojson] [--svg FILE]
//   lanercnn-client maps list|ingest|versions|info|delete|lanes ...
//   lanercnn-client health [--wait SECONDS]
//   lanercnn-client status | reload [--version V]
//   lanercnn-client bench SCENE... [--concurrency N] [--duration S] [--batch N] [--scenes-total N]
//
// Exit codes: 0 success, 1 the call failed (or health is not SERVING), 2 bad
// command line or unreadable input.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <optional>
#include <sstream>
#include <thread>

#include "absl/strings/str_format.h"
#include "google/protobuf/util/json_util.h"
#include "bench.h"
#include "lanercnn/client/client.h"
#include "output.h"
#include "scene_file.h"
#include "svg.h"

namespace lanercnn::client {
namespace {

int Fail(const RpcError& e) {
  std::cerr << "lanercnn-client: " << e.ToString() << "\n";
  return 1;
}

int Usage(const std::string& message) {
  std::cerr << "lanercnn-client: " << message << "\n";
  return 2;
}

bool WriteFile(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  return static_cast<bool>(out);
}

bool ParseNumbers(const std::string& text, size_t n, std::vector<double>& out) {
  out.clear();
  std::stringstream ss(text);
  std::string part;
  while (std::getline(ss, part, ',')) {
    try {
      out.push_back(std::stod(part));
    } catch (...) {
      return false;
    }
  }
  return out.size() == n;
}

struct Global {
  std::string server = "127.0.0.1:50051";
  double timeout = 10.0;
  std::string token_file;
  bool tls = false;
  std::string tls_ca, tls_server_name;
};

absl::StatusOr<ClientOptions> MakeOptions(const Global& g) {
  ClientOptions o;
  o.target = g.server;
  o.timeout_seconds = g.timeout;
  o.tls = g.tls;
  o.tls_ca_file = g.tls_ca;
  o.tls_server_name = g.tls_server_name;
  if (!g.token_file.empty()) {
    std::string token;
    if (!ReadFileBytes(g.token_file, token)) {
      return absl::NotFoundError("--token-file: cannot read " + g.token_file);
    }
    while (!token.empty() && std::isspace(static_cast<unsigned char>(token.back())))
      token.pop_back();
    o.token = token;
  } else if (const char* env = std::getenv("LANERCNN_AUTH_TOKEN"); env != nullptr) {
    o.token = env;
  }
  if (RpcError e = CheckOptionFiles(o); !e.ok()) return absl::InvalidArgumentError(e.message);
  return o;
}

struct PredictArgs {
  std::string scene;
  std::string request_json;
  std::string map_id;
  double at = NAN;
  std::string format = "table";
  std::string svg;
  int modes = 0;
  std::string targets;
  bool focal = false;
  std::string request_id;
  bool print_request = false;
  bool local_coordinates = false;
  std::string out;
  int64_t map_version = 0;  // Pins a held map version; 0: the latest.
};

absl::StatusOr<v1::PredictRequest> LoadRequest(const PredictArgs& a, const std::string& scene) {
  if (!a.request_json.empty()) {
    std::string text;
    if (!ReadFileBytes(a.request_json, text)) {
      return absl::NotFoundError("cannot read " + a.request_json);
    }
    v1::PredictRequest r;
    auto s = google::protobuf::util::JsonStringToMessage(text, &r);
    if (!s.ok()) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s: not a PredictRequest in JSON: %s", a.request_json, s.ToString()));
    }
    return r;
  }
  SceneFileOptions o;
  o.map_id = a.map_id;
  if (std::isfinite(a.at)) o.at = a.at;
  o.focal_only = a.focal;
  auto r = ReadSceneFile(scene, o);
  if (!r.ok()) return r.status();
  if (a.modes > 0) r->set_num_modes(a.modes);
  if (a.map_version > 0) r->set_map_version(a.map_version);
  if (!a.request_id.empty()) r->set_request_id(a.request_id);
  if (!a.targets.empty()) {
    r->clear_target_actor_ids();
    std::stringstream ss(a.targets);
    std::string id;
    while (std::getline(ss, id, ',')) {
      if (!id.empty()) r->add_target_actor_ids(id);
    }
  }
  return r;
}

int RunPredict(const ClientOptions& options, const PredictArgs& a) {
  if (a.scene.empty() && a.request_json.empty()) return Usage("predict needs SCENE or --request");
  auto request = LoadRequest(a, a.scene);
  if (!request.ok()) return Usage(std::string(request.status().message()));
  if (a.print_request) {
    std::cout << ToJson(*request) << "\n";
    return 0;
  }
  Client client(options);
  auto r = client.Predict(*request);
  if (!r.ok()) return Fail(r.error);
  std::string text;
  if (a.format == "json") {
    text = ToJson(r.value) + "\n";
  } else if (a.format == "geojson") {
    // WGS84 when the map is geo-referenced, so the file overlays the map's
    // lane export; the frame is the answering version's.
    std::optional<geo::LocalFrame> wgs84;
    if (!a.local_coordinates) {
      auto map = client.GetMap(r.value.map_id(), r.value.map_version());
      if (!map.ok()) return Fail(map.error);
      auto frame = Wgs84FrameOf(map.value.frame());
      if (frame.ok()) wgs84.emplace(*frame);
    }
    auto geojson = ToGeoJson(*request, r.value, wgs84 ? &*wgs84 : nullptr);
    if (!geojson.ok()) {
      std::cerr << "lanercnn-client: " << geojson.status().message() << "\n";
      return 1;
    }
    text = *geojson;
  } else {
    text = FormatTable(*request, r.value);
  }
  if (!a.out.empty()) {
    if (!WriteFile(a.out, text)) return Usage("cannot write " + a.out);
  } else {
    std::cout << text;
  }
  if (!a.svg.empty()) {
    const std::vector<double> b = SceneBounds(*request, r.value, 15.0);
    v1::QueryLanesRequest q;
    q.set_map_id(request->map_id());
    q.set_map_version(r.value.map_version());
    q.set_include_boundaries(true);
    q.mutable_bbox()->set_min_x(b[0]);
    q.mutable_bbox()->set_min_y(b[1]);
    q.mutable_bbox()->set_max_x(b[2]);
    q.mutable_bbox()->set_max_y(b[3]);
    auto lanes = client.QueryAllLanes(q);
    if (!lanes.ok()) return Fail(lanes.error);
    if (!WriteFile(a.svg, RenderSvg(*request, r.value, lanes.value))) {
      return Usage("cannot write " + a.svg);
    }
    std::cerr << "wrote " << a.svg << "\n";
  }
  return 0;
}

}  // namespace
}  // namespace lanercnn::client

int main(int argc, char** argv) {
  using namespace lanercnn::client;
  namespace v1 = lanercnn::v1;
  CLI::App app("lanercnn-client: predict, manage maps, check and load-test a LaneRCNN server",
               "lanercnn-client");
  app.require_subcommand(1);
  Global g;
  if (const char* env = std::getenv("LANERCNN_SERVER"); env != nullptr) g.server = env;
  app.add_option("--server", g.server,
                 "host:port of the server [$LANERCNN_SERVER or 127.0.0.1:50051]");
  app.add_option("--timeout", g.timeout, "deadline of each call, seconds [10]");
  app.add_option("--token-file", g.token_file,
                 "file with the bearer token for writes [else $LANERCNN_AUTH_TOKEN]");
  app.add_flag("--tls", g.tls, "use TLS (system roots unless --tls-ca)");
  app.add_option("--tls-ca", g.tls_ca, "PEM file of the CA that signed the server certificate");
  app.add_option("--tls-server-name", g.tls_server_name, "name to check in the certificate");

  PredictArgs pa;
  CLI::App* predict = app.add_subcommand("predict", "forecast one scene file");
  predict->add_option("scene", pa.scene,
                      "scene JSON, INTERACTION vehicle_tracks CSV or Argoverse 1 CSV");
  predict->add_option("--request", pa.request_json, "send this PredictRequest JSON instead");
  predict->add_option("--map-id", pa.map_id, "map id (default: the file's)");
  predict->add_option("--map-version", pa.map_version,
                      "pin this held map version (maps versions lists them) [the latest]")
      ->check(CLI::Range(int64_t{1}, INT64_MAX));
  predict->add_option("--at", pa.at, "present time, seconds on the file's clock");
  predict->add_option("--format", pa.format, "table, json or geojson [table]")
      ->check(CLI::IsMember({"table", "json", "geojson"}));
  predict->add_option("-o,--output", pa.out, "write the output here instead of stdout");
  predict->add_option("--svg", pa.svg, "also write an SVG picture (lanes, histories, forecasts)");
  predict->add_option("--modes", pa.modes, "K, trajectories per actor [server default 6]");
  predict->add_option("--targets", pa.targets, "comma-separated actor ids to forecast");
  predict->add_flag("--focal", pa.focal, "forecast only the file's focal actors (Argoverse AGENT)");
  predict->add_option("--request-id", pa.request_id, "request id for the server's logs");
  predict->add_flag("--local-coordinates", pa.local_coordinates,
                    "geojson: keep the map's local metres even when it is geo-referenced");
  predict->add_flag("--print-request", pa.print_request,
                    "print the PredictRequest as JSON and exit (converts CSV windows)");

  CLI::App* maps = app.add_subcommand("maps", "list, ingest, inspect, delete and query maps");
  maps->require_subcommand(1);
  bool json = false;
  CLI::App* maps_list = maps->add_subcommand("list", "list the stored maps");
  maps_list->add_flag("--json", json, "print JSON");
  std::string file, map_id, origin;
  int64_t expected = -1;
  CLI::App* maps_ingest = maps->add_subcommand("ingest", "upload a map file into the store");
  maps_ingest->add_option("file", file, "map file (.osm, .xml, .json, .csv, optionally .gz)")
      ->required();
  maps_ingest->add_option("--map-id", map_id, "map id [file name without extensions]");
  maps_ingest->add_option("--origin", origin, "Lanelet2: LAT,LON of the local origin");
  maps_ingest->add_option("--expected-version", expected,
                          "ingest only if the current version is this (0: must be new)");
  int64_t map_version = 0;
  CLI::App* maps_versions =
      maps->add_subcommand("versions", "the held versions of one map, newest first");
  maps_versions->add_option("map_id", map_id)->required();
  maps_versions->add_flag("--json", json, "print JSON");
  CLI::App* maps_info = maps->add_subcommand("info", "metadata of one map");
  maps_info->add_option("map_id", map_id)->required();
  maps_info->add_option("--version", map_version, "this held version [the latest]")
      ->check(CLI::Range(int64_t{1}, INT64_MAX));
  maps_info->add_flag("--json", json, "print JSON");
  CLI::App* maps_delete = maps->add_subcommand("delete", "delete a map (every held version)");
  maps_delete->add_option("map_id", map_id)->required();
  maps_delete->add_option("--expected-version", expected, "delete only at this version");
  maps_delete->add_option("--version", map_version, "delete only this held version")
      ->check(CLI::Range(int64_t{1}, INT64_MAX));
  std::string bbox, point;
  double radius = 10.0;
  bool boundaries = false;
  CLI::App* maps_lanes = maps->add_subcommand("lanes", "lanes in a box or around a point");
  maps_lanes->add_option("map_id", map_id)->required();
  maps_lanes->add_option("--bbox", bbox, "X0,Y0,X1,Y1");
  maps_lanes->add_option("--point", point, "X,Y (with --radius)");
  maps_lanes->add_option("--radius", radius, "metres around --point [10]");
  maps_lanes->add_flag("--boundaries", boundaries, "include lane boundaries (JSON)");
  maps_lanes->add_flag("--json", json, "print JSON");

  std::string service;
  double wait = 0;
  CLI::App* health = app.add_subcommand("health", "grpc.health.v1 check (exit 0 when SERVING)");
  health->add_option("--service", service, "service name [\"\" = the server]");
  health->add_option("--wait", wait, "poll up to this many seconds for SERVING");

  bool include_maps = false;
  CLI::App* status = app.add_subcommand("status", "Admin.GetServerStatus as JSON");
  status->add_flag("--maps", include_maps, "also list the maps");
  int64_t version = -1;
  CLI::App* reload = app.add_subcommand("reload", "Admin.ReloadModel (needs the token)");
  reload->add_option("--version", version, "model version [the highest]");

  std::vector<std::string> scenes;
  BenchOptions bo;
  bool bench_json = false;
  int bench_modes = 0;
  std::string bench_map;
  CLI::App* bench = app.add_subcommand("bench", "load-test Predict with a set of scenes");
  bench->add_option("scenes", scenes, "scene files (as for predict)")->required();
  bench->add_option("--concurrency,-c", bo.concurrency, "requests in flight [4]");
  bench->add_option("--duration,-d", bo.duration_seconds, "measured seconds [10]");
  bench->add_option("--warmup", bo.warmup_seconds, "uncounted seconds first [1]");
  bench->add_option("--modes", bench_modes, "K per request [server default]");
  bench->add_option("--map-id", bench_map, "map id for every scene");
  bench->add_flag("--channel-per-thread", bo.channel_per_thread, "one connection per thread");
  bench->add_option("--batch", bo.batch, "scenes per call; > 1 sends PredictBatch calls [1]");
  bench->add_option("--scenes-total", bo.max_scenes,
                    "stop after this many measured scenes (0: run for --duration) [0]");
  bench->add_flag("--json", bench_json, "print JSON");

  CLI11_PARSE(app, argc, argv);
  const absl::StatusOr<ClientOptions> made = MakeOptions(g);
  if (!made.ok()) return Usage(std::string(made.status().message()));
  const ClientOptions& options = *made;

  if (*predict) return RunPredict(options, pa);
  if (*maps) {
    Client client(options);
    if (*maps_list) {
      auto r = client.ListAllMaps();
      if (!r.ok()) return Fail(r.error);
      if (json) {
        v1::ListMapsResponse all;
        for (const auto& m : r.value) *all.add_maps() = m;
        std::cout << ToJson(all) << "\n";
      } else {
        std::cout << FormatMapTable(r.value);
      }
      return 0;
    }
    if (*maps_ingest) {
      v1::IngestOptions io;
      if (!origin.empty()) {
        std::vector<double> ll;
        if (!ParseNumbers(origin, 2, ll)) return Usage("--origin wants LAT,LON");
        io.set_origin_lat(ll[0]);
        io.set_origin_lon(ll[1]);
      }
      std::string bytes;
      if (!ReadFileBytes(file, bytes)) return Usage("cannot read " + file);
      v1::IngestMapHeader header;
      header.set_map_id(map_id.empty() ? MapIdFromFileName(file) : map_id);
      header.set_file_name(file.substr(file.find_last_of('/') + 1));
      *header.mutable_options() = io;
      if (expected >= 0) header.set_expected_version(expected);
      auto r = client.IngestMap(header, bytes);
      if (!r.ok()) return Fail(r.error);
      const auto& m = r.value;
      std::printf(
          "ingested %s v%lld (previous v%lld) from %s: %lld lanes, %lld segments, %lld "
          "relations (%lld inferred), %lld warnings, %.2f s\n",
          m.map_id().c_str(), static_cast<long long>(m.version()),
          static_cast<long long>(m.previous_version()), header.file_name().c_str(),
          static_cast<long long>(m.lane_count()), static_cast<long long>(m.segment_count()),
          static_cast<long long>(m.relation_count()),
          static_cast<long long>(m.inferred_relation_count()),
          static_cast<long long>(m.warning_count()), m.elapsed_seconds());
      for (const std::string& w : m.warnings()) std::printf("  warning: %s\n", w.c_str());
      for (int64_t v : m.pruned_versions()) {
        std::printf("  pruned v%lld (the server keeps the newest versions)\n",
                    static_cast<long long>(v));
      }
      return 0;
    }
    if (*maps_versions) {
      auto r = client.ListAllMapVersions(map_id);
      if (!r.ok()) return Fail(r.error);
      if (json) {
        v1::ListMapVersionsResponse all;
        for (const auto& m : r.value) *all.add_versions() = m;
        std::cout << ToJson(all) << "\n";
      } else {
        std::cout << FormatMapTable(r.value);
      }
      return 0;
    }
    if (*maps_info) {
      auto r = client.GetMap(map_id, map_version > 0 ? std::optional<int64_t>(map_version)
                                                     : std::nullopt);
      if (!r.ok()) return Fail(r.error);
      std::cout << (json ? ToJson(r.value) + "\n" : FormatMapInfo(r.value));
      return 0;
    }
    if (*maps_delete) {
      auto r = client.DeleteMap(
          map_id, expected >= 1 ? std::optional<int64_t>(expected) : std::nullopt,
          map_version > 0 ? std::optional<int64_t>(map_version) : std::nullopt);
      if (!r.ok()) return Fail(r.error);
      for (int64_t v : r.value.deleted_versions()) {
        std::printf("deleted %s v%lld\n", r.value.map_id().c_str(), static_cast<long long>(v));
      }
      return 0;
    }
    if (*maps_lanes) {
      v1::QueryLanesRequest q;
      q.set_map_id(map_id);
      q.set_include_boundaries(boundaries);
      std::vector<double> v;
      if (!bbox.empty()) {
        if (!ParseNumbers(bbox, 4, v)) return Usage("--bbox wants X0,Y0,X1,Y1");
        q.mutable_bbox()->set_min_x(v[0]);
        q.mutable_bbox()->set_min_y(v[1]);
        q.mutable_bbox()->set_max_x(v[2]);
        q.mutable_bbox()->set_max_y(v[3]);
      } else if (!point.empty()) {
        if (!ParseNumbers(point, 2, v)) return Usage("--point wants X,Y");
        q.mutable_circle()->mutable_center()->set_x(v[0]);
        q.mutable_circle()->mutable_center()->set_y(v[1]);
        q.mutable_circle()->set_radius(radius);
      } else {
        return Usage("maps lanes needs --bbox or --point");
      }
      auto r = client.QueryAllLanes(q);
      if (!r.ok()) return Fail(r.error);
      if (json) {
        v1::QueryLanesResponse all;
        all.set_map_id(map_id);
        for (const auto& l : r.value) *all.add_lanes() = l;
        std::cout << ToJson(all) << "\n";
      } else {
        std::cout << FormatLaneTable(r.value);
      }
      return 0;
    }
  }
  if (*health) {
    ClientOptions o = options;
    o.timeout_seconds = std::min(o.timeout_seconds, 2.0);
    Client client(o);
    const auto until = std::chrono::steady_clock::now() +
                       std::chrono::milliseconds(static_cast<int64_t>(wait * 1000));
    while (true) {
      auto r = client.CheckHealth(service);
      const bool serving = r.ok() && r.value == Health::kServing;
      if (serving || std::chrono::steady_clock::now() >= until) {
        if (r.ok()) {
          std::cout << HealthName(r.value) << "\n";
        } else {
          std::cerr << "lanercnn-client: " << r.error.ToString() << "\n";
        }
        return serving ? 0 : 1;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
  }
  if (*status) {
    Client client(options);
    auto r = client.GetServerStatus(include_maps);
    if (!r.ok()) return Fail(r.error);
    std::cout << ToJson(r.value) << "\n";
    return 0;
  }
  if (*reload) {
    Client client(options);
    auto r = client.ReloadModel(version >= 1 ? std::optional<int64_t>(version) : std::nullopt);
    if (!r.ok()) return Fail(r.error);
    std::cout << ToJson(r.value) << "\n";
    return 0;
  }
  if (*bench) {
    for (const std::string& s : scenes) {
      SceneFileOptions so;
      so.map_id = bench_map;
      auto r = ReadSceneFile(s, so);
      if (!r.ok()) return Usage(std::string(r.status().message()));
      if (bench_modes > 0) r->set_num_modes(bench_modes);
      bo.scenes.push_back(*std::move(r));
    }
    const BenchResult result = RunBench(options, bo);
    std::cout << (bench_json ? BenchResultJson(bo, result) : FormatBenchResult(bo, result));
    return result.by_code.count("OK") > 0 && result.by_code.size() == 1 ? 0 : 1;
  }
  return 2;
}
