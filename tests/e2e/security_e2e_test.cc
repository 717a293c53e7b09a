// End to end: what a hostile or careless remote caller can and cannot do.
// No request field becomes a server-side path or SQL text; writes without
// the token change nothing; requests over the limits are refused before any
// map or model work; clients that vanish mid-call, cancel their streams or
// set 1 ms deadlines leave the server serving.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <set>
#include <thread>
#include <vector>

#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "e2e/e2e_support.h"
#include "grpcpp/create_channel.h"
#include "grpcpp/security/credentials.h"
#include "e2e/process_support.h"
#include "lanercnn/mapdb/map_store.h"
#include "lanercnn/v1/forecaster.grpc.pb.h"

namespace lanercnn::testing {
namespace {

using grpc::StatusCode;

std::set<std::string> FilesUnder(const std::filesystem::path& dir) {
  std::set<std::string> files;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir)) {
    files.insert(std::filesystem::relative(e.path(), dir).string());
  }
  return files;
}

// What a client can see of the store: id, version, checksum and lane count
// of every map.
std::vector<std::string> StoreView(client::Client& c) {
  auto maps = c.ListAllMaps();
  EXPECT_TRUE(maps.ok()) << maps.error.ToString();
  std::vector<std::string> view;
  for (const v1::MapInfo& m : maps.value) {
    view.push_back(absl::StrFormat("%s v%d %s %d", m.map_id(), m.version(), m.source_sha256(),
                                   m.stats().lane_count()));
  }
  return view;
}

bool IsOneOf(StatusCode code, std::initializer_list<StatusCode> codes) {
  for (StatusCode c : codes) {
    if (c == code) return true;
  }
  return false;
}

// A server whose writes need `token`, holding the demo map.
std::unique_ptr<TestServer> StartWithToken(const std::filesystem::path& dir,
                                           const std::string& token) {
  server::ServerConfig config = TestConfig(dir);
  config.auth_token = token;
  auto ts = StartTestServer(config, dir);
  if (ts != nullptr) {
    client::Client admin(ts->ClientOptionsFor(token));
    IngestDemoMap(admin);
  }
  return ts;
}

TEST(SecurityE2E, NoRequestFieldBecomesAPathOrSqlText) {
  const auto dir = MakeTempDir("security_e2e");
  auto ts = StartWithToken(dir, "tok");
  ASSERT_NE(ts, nullptr);
  client::Client admin(ts->ClientOptionsFor("tok"));
  const std::vector<std::string> before = StoreView(admin);
  const std::set<std::string> files_before = FilesUnder(dir);

  // Names that would escape the store's directory if used as paths, and map
  // ids that would match (or drop) rows if pasted into SQL or a LIKE pattern.
  const std::string tag = "lanercnn_escape_" + std::to_string(getpid());
  const std::vector<std::string> escapes = {"../" + tag, "/tmp/" + tag, "..",
                                            "demo_intersection/../" + tag};
  std::vector<std::string> hostile_ids = {
      "demo_intersection' OR '1'='1",
      "demo_intersection'; DROP TABLE maps; --",
      "x\"; DELETE FROM maps; --",
      "x' UNION SELECT map_id FROM maps --",
      "demo%",
      "demo_intersectio_",  // A valid id that only a LIKE pattern would match.
      "DEMO_INTERSECTION",  // Ids are case-sensitive bytes, not collated.
      std::string("demo_intersection\0x", 19),
      std::string(129, 'a'),
  };
  hostile_ids.insert(hostile_ids.end(), escapes.begin(), escapes.end());

  for (const std::string& id : hostile_ids) {
    SCOPED_TRACE(id);
    const auto refused = {StatusCode::INVALID_ARGUMENT, StatusCode::NOT_FOUND};
    v1::PredictRequest predict = DemoRequest();
    predict.set_map_id(id);
    EXPECT_TRUE(IsOneOf(admin.Predict(predict).error.code, refused));
    EXPECT_TRUE(IsOneOf(admin.GetMap(id).error.code, refused));
    EXPECT_TRUE(IsOneOf(admin.DeleteMap(id).error.code, refused));
    v1::QueryLanesRequest query;
    query.set_map_id(id);
    query.mutable_bbox()->set_min_x(-1e6);
    query.mutable_bbox()->set_min_y(-1e6);
    query.mutable_bbox()->set_max_x(1e6);
    query.mutable_bbox()->set_max_y(1e6);
    EXPECT_TRUE(IsOneOf(admin.QueryLanes(query).error.code, refused));
    EXPECT_EQ(admin.ListMaps(0, id).error.code, StatusCode::INVALID_ARGUMENT);
    if (!mapdb::ValidateMapId(id).ok()) {
      EXPECT_EQ(admin.IngestMapFile(DemoMapPath(), id).error.code, StatusCode::INVALID_ARGUMENT);
    }
  }

  // The upload's file name is a label: one with a directory is refused, and
  // one that looks like SQL is stored verbatim as data.
  const std::string osm = Slurp(DemoMapPath());
  for (const std::string& name : escapes) {
    if (name.find('/') == std::string::npos) continue;
    SCOPED_TRACE(name);
    auto r = admin.IngestMap(UploadHeader("probe", name), osm);
    EXPECT_EQ(r.error.code, StatusCode::INVALID_ARGUMENT);
  }
  const std::string sql_name = "x.osm'); DROP TABLE maps; --";
  auto stored = admin.IngestMap(UploadHeader("probe", sql_name), osm);
  ASSERT_TRUE(stored.ok()) << stored.error.ToString();
  EXPECT_EQ(stored.value.map().source_file_name(), sql_name);
  auto dotdot = admin.IngestMap(UploadHeader("probe2", ".."), osm);
  if (dotdot.ok()) {
    EXPECT_EQ(dotdot.value.map().source_file_name(), "..");
  }
  EXPECT_EQ(admin.DeleteMap("probe").error.code, StatusCode::OK);
  admin.DeleteMap("probe2");

  // Nothing changed but what was asked for, and nothing was written outside.
  EXPECT_EQ(StoreView(admin), before);
  EXPECT_TRUE(admin.Predict(DemoRequest()).ok());
  ts.reset();
  std::set<std::string> files_after = FilesUnder(dir);
  for (const std::string& f : files_before) files_after.erase(f);
  for (const std::string& f : files_after) {
    // SQLite's own side files come and go with the connection.
    EXPECT_TRUE(f.rfind("maps.db", 0) == 0) << "unexpected file " << f;
  }
  EXPECT_FALSE(std::filesystem::exists(dir.parent_path() / tag));
  EXPECT_FALSE(std::filesystem::exists("/tmp/" + tag));
  EXPECT_FALSE(std::filesystem::exists(std::filesystem::current_path().parent_path() / tag));
  EXPECT_EQ(Sh(std::string(LANERCNN_MAP_BIN) + " validate --db " + (dir / "maps.db").string()),
            0);
}

TEST(SecurityE2E, WritesWithoutTheTokenChangeNothing) {
  const auto dir = MakeTempDir("security_token_e2e");
  auto ts = StartWithToken(dir, "right-token");
  ASSERT_NE(ts, nullptr);
  client::Client admin(ts->ClientOptionsFor("right-token"));
  const std::vector<std::string> before = StoreView(admin);
  const auto model_before = admin.GetServerStatus().value.model().weights_sha256();

  for (const std::string token : {"", "wrong-token", "right-token-and-more", "Right-Token", "right", "right-tokeN"}) {
    SCOPED_TRACE("token '" + token + "'");
    client::Client c(ts->ClientOptionsFor(token));
    EXPECT_EQ(c.IngestMapFile(DemoMapPath()).error.code, StatusCode::UNAUTHENTICATED);
    EXPECT_EQ(c.IngestMapFile(DemoMapPath(), "another_map").error.code,
              StatusCode::UNAUTHENTICATED);
    EXPECT_EQ(c.DeleteMap("demo_intersection").error.code, StatusCode::UNAUTHENTICATED);
    EXPECT_EQ(c.DeleteMap("demo_intersection", 1).error.code, StatusCode::UNAUTHENTICATED);
    EXPECT_EQ(c.ReloadModel().error.code, StatusCode::UNAUTHENTICATED);
    EXPECT_EQ(StoreView(admin), before);
  }
  EXPECT_EQ(admin.GetServerStatus().value.model().weights_sha256(), model_before);
  // The refusals left reads and the right token working.
  client::Client anonymous(ts->ClientOptionsFor(""));
  EXPECT_TRUE(anonymous.Predict(DemoRequest()).ok());
  EXPECT_TRUE(admin.DeleteMap("demo_intersection").ok());
  EXPECT_TRUE(StoreView(admin).empty());
}

TEST(SecurityE2E, RequestsOverTheLimitsAreRefusedBeforeAnyWork) {
  const auto dir = MakeTempDir("security_limits_e2e");
  {
    auto ts = StartTestServer(TestConfig(dir), dir);
    ASSERT_NE(ts, nullptr);
    IngestDemoMap(*ts->client);
  }
  // The same store under tight limits.
  server::ServerConfig config = TestConfig(dir);
  config.limits.max_actors_per_request = 8;
  config.limits.max_states_per_actor = 30;
  config.limits.max_receive_message_bytes = 64 << 10;
  config.limits.max_map_bytes = 8 << 10;  // The demo map is 29 KB.
  auto ts = StartTestServer(config, dir);
  ASSERT_NE(ts, nullptr);
  client::Client& c = *ts->client;
  server::RegionCache& regions = ts->server->core().regions();
  const auto lookups = [&] { return regions.hits() + regions.misses(); };
  const int64_t lookups_before = lookups();
  const std::vector<std::string> maps_before = StoreView(c);

  const v1::PredictRequest demo = DemoRequest();
  ASSERT_GT(demo.actors_size(), 0);
  v1::PredictRequest many_actors = demo;
  while (many_actors.actors_size() <= 8) {
    v1::Actor* a = many_actors.add_actors();
    *a = demo.actors(0);
    a->set_id("copy_" + std::to_string(many_actors.actors_size()));
  }
  auto r = c.Predict(many_actors);
  EXPECT_EQ(r.error.code, StatusCode::RESOURCE_EXHAUSTED);
  ASSERT_TRUE(r.error.quota_failure().has_value());
  EXPECT_EQ(r.error.quota_failure()->violations(0).subject(), "max_actors_per_request");

  v1::PredictRequest long_history = demo;
  v1::Actor* first = long_history.mutable_actors(0);
  while (first->states_size() <= 30) *first->add_states() = first->states(0);
  r = c.Predict(long_history);
  EXPECT_EQ(r.error.code, StatusCode::RESOURCE_EXHAUSTED);
  ASSERT_TRUE(r.error.quota_failure().has_value());
  EXPECT_EQ(r.error.quota_failure()->violations(0).subject(), "max_states_per_actor");

  // Over the message size: gRPC refuses it before the handler runs.
  v1::PredictRequest huge = demo;
  huge.set_request_id(std::string(100 << 10, 'x'));
  EXPECT_EQ(c.Predict(huge).error.code, StatusCode::RESOURCE_EXHAUSTED);

  // A stream tick over the limits answers its own status; the stream goes on.
  auto ticks = c.PredictStream({many_actors, demo});
  ASSERT_TRUE(ticks.ok()) << ticks.error.ToString();
  ASSERT_EQ(ticks.value.size(), 2u);
  EXPECT_EQ(ticks.value[0].status().code(), static_cast<int>(StatusCode::RESOURCE_EXHAUSTED));
  EXPECT_EQ(ticks.value[1].status().code(), 0);
  EXPECT_EQ(lookups(), lookups_before + 1);  // Only the good tick touched the map.

  // Uploads over max_map_bytes: a header that says so, and one that lies.
  const std::string osm = Slurp(DemoMapPath());
  auto declared = c.IngestMap(UploadHeader("big", "demo.osm"), osm);
  EXPECT_EQ(declared.error.code, StatusCode::RESOURCE_EXHAUSTED);
  v1::IngestMapHeader lying = UploadHeader("big", "demo.osm");
  lying.set_total_size(1000);
  auto streamed = c.IngestMap(lying, osm, 4 << 10);
  EXPECT_TRUE(IsOneOf(streamed.error.code,
                      {StatusCode::RESOURCE_EXHAUSTED, StatusCode::INVALID_ARGUMENT}))
      << streamed.error.ToString();
  EXPECT_EQ(StoreView(c), maps_before);

  // Within the limits everything still works.
  EXPECT_TRUE(c.Predict(demo).ok());
}

// Waits (bounded) until the server has no request in flight and no open
// stream; returns the last status seen.
v1::ServerStatus WaitIdle(client::Client& c) {
  v1::ServerStatus s;
  for (int i = 0; i < 600; ++i) {
    auto r = c.GetServerStatus();
    EXPECT_TRUE(r.ok()) << r.error.ToString();
    s = r.value;
    if (s.requests_in_flight() == 0 && s.open_streams() == 0) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return s;
}

TEST(SecurityE2E, VanishingClientsAndTinyDeadlinesLeaveTheServerHealthy) {
  const auto dir = MakeTempDir("security_clients_e2e");
  auto ts = StartTestServer(TestConfig(dir), dir);
  ASSERT_NE(ts, nullptr);
  client::Client& c = *ts->client;
  IngestDemoMap(c);
  const v1::PredictRequest demo = DemoRequest();

  // Streams cancelled after one answer, or abandoned with ticks unread, each
  // on its own connection.
  for (int round = 0; round < 4; ++round) {
    grpc::ChannelArguments args;
    args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
    auto channel =
        grpc::CreateCustomChannel(ts->server->address(), grpc::InsecureChannelCredentials(), args);
    auto stub = v1::Forecaster::NewStub(channel);
    grpc::ClientContext context;
    auto stream = stub->PredictStream(&context);
    for (int i = 0; i < 4; ++i) {
      v1::PredictRequest tick = demo;
      tick.set_request_id("tick_" + std::to_string(i));
      if (!stream->Write(tick)) break;
    }
    if (round % 2 == 0) {
      v1::PredictStreamResponse answer;
      EXPECT_TRUE(stream->Read(&answer));
      context.TryCancel();
      EXPECT_EQ(stream->Finish().error_code(), StatusCode::CANCELLED);
    } else {
      context.TryCancel();  // Gone without reading anything.
    }
  }

  // 1 ms deadlines, unary and streamed, from several threads at once.
  client::ClientOptions hurried = ts->ClientOptionsFor();
  hurried.timeout_seconds = 0.001;
  std::mutex mutex;
  std::vector<std::string> unexpected;
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&] {
      client::Client h(hurried);
      for (int i = 0; i < 10; ++i) {
        const client::RpcError unary = h.Predict(demo).error;
        const client::RpcError stream = h.PredictStream({demo, demo, demo}).error;
        for (const client::RpcError& e : {unary, stream}) {
          // Expired calls wait in the queue until a worker discards them but
          // no longer count against its bound: no RESOURCE_EXHAUSTED here.
          if (IsOneOf(e.code, {StatusCode::DEADLINE_EXCEEDED, StatusCode::OK})) continue;
          std::lock_guard lock(mutex);
          unexpected.push_back(e.ToString());
        }
      }
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_TRUE(unexpected.empty()) << absl::StrJoin(unexpected, "\n");

  // A client process killed with SIGKILL while its calls are in flight.
  const pid_t pid = fork();
  if (pid == 0) {
    const std::string bin = LANERCNN_CLIENT_BIN;
    const std::string target = ts->server->address();
    const std::string scene = DemoScenePath();
    ::close(1);
    ::close(2);
    execl(bin.c_str(), bin.c_str(), "--server", target.c_str(), "bench", scene.c_str(),
          "--concurrency", "8", "--duration", "60", "--warmup", "0", nullptr);
    _exit(127);
  }
  // Kill it once the server sees its calls.
  for (int i = 0; i < 600 && c.GetServerStatus().value.requests_in_flight() == 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  kill(pid, SIGKILL);
  waitpid(pid, nullptr, 0);

  const v1::ServerStatus after = WaitIdle(c);
  EXPECT_EQ(after.requests_in_flight(), 0);
  EXPECT_EQ(after.open_streams(), 0);
  EXPECT_EQ(after.state(), v1::SERVING_STATE_SERVING);
  auto health = c.CheckHealth();
  ASSERT_TRUE(health.ok()) << health.error.ToString();
  EXPECT_EQ(health.value, client::Health::kServing);
  auto ok = c.Predict(demo);
  ASSERT_TRUE(ok.ok()) << ok.error.ToString();
  EXPECT_EQ(ok.value.forecasts_size(), 5);  // The demo scene's four vehicles and its pedestrian.
}

}  // namespace
}  // namespace lanercnn::testing
