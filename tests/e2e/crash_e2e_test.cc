// Faults during ingest: `lanercnn-map ingest` and a server handling an
// IngestMap upload are killed with SIGKILL at seeded random moments, and an
// ingest runs out of disk. After
// each kill the store must open, pass `lanercnn-map validate` (SQLite and
// R*Tree integrity, segment/index consistency) and hold the map either at the
// version it had or, when the kill came after the commit, at the next one —
// never a half-written map. The server, restarted on the same store, serves
// the version the store holds.
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <random>
#include <thread>

#include "absl/strings/str_format.h"
#include "e2e/e2e_support.h"
#include "e2e/process_support.h"
#include "lanercnn/mapdb/map_store.h"

namespace lanercnn::testing {
namespace {

constexpr int kLanes = 60;           // Parallel eastbound lanelets.
constexpr int kPointsPerBound = 81;  // 10 m apart: 800 m lanes, ~48 000 segments in all.

// A Lanelet2 map big enough that its ingest takes a while: kLanes straight
// lanes side by side, each 800 m long, sharing their bounds.
void WriteGridMap(const std::filesystem::path& path) {
  std::ofstream out(path);
  out << "<?xml version='1.0' encoding='UTF-8'?>\n<osm version='0.6' generator='crash_e2e_test'>\n";
  const double lat0 = 49.0, lon0 = 8.4;
  const double dlat = 3.5 / 111'195.0;                // 3.5 m lanes.
  const double dlon = 10.0 / (111'195.0 * 0.656059);  // 10 m at lat 49.
  for (int b = 0; b <= kLanes; ++b) {
    for (int p = 0; p < kPointsPerBound; ++p) {
      out << absl::StrFormat(
          "  <node id='%d' visible='true' version='1' lat='%.9f' lon='%.9f' />\n",
          1 + b * kPointsPerBound + p, lat0 + b * dlat, lon0 + p * dlon);
    }
  }
  for (int b = 0; b <= kLanes; ++b) {
    out << absl::StrFormat("  <way id='%d' visible='true' version='1'>\n", 100000 + b);
    for (int p = 0; p < kPointsPerBound; ++p) {
      out << absl::StrFormat("    <nd ref='%d' />\n", 1 + b * kPointsPerBound + p);
    }
    out << "    <tag k='type' v='line_thin' />\n    <tag k='subtype' v='dashed' />\n  </way>\n";
  }
  for (int l = 0; l < kLanes; ++l) {
    out << absl::StrFormat(
        "  <relation id='%d' visible='true' version='1'>\n"
        "    <member type='way' ref='%d' role='left' />\n"
        "    <member type='way' ref='%d' role='right' />\n"
        "    <tag k='type' v='lanelet' />\n    <tag k='subtype' v='road' />\n"
        "    <tag k='one_way' v='yes' />\n  </relation>\n",
        200000 + l, 100000 + l + 1, 100000 + l);
  }
  out << "</osm>\n";
}

// The map's version and lane count in the store, after checking that the
// store opens and validates. -1 when the map is absent.
struct StoredMap {
  int64_t version = -1;
  int64_t lanes = 0;
};

StoredMap CheckStore(const std::filesystem::path& store_path, const std::string& map_id) {
  EXPECT_EQ(Sh(std::string(LANERCNN_MAP_BIN) + " validate --db " + store_path.string()), 0)
      << "store fails validation after the kill";
  auto store = mapdb::MapStore::Open(store_path.string());
  EXPECT_TRUE(store.ok()) << store.status();
  if (!store.ok()) return {};
  auto info = (*store)->GetMap(map_id);
  if (!info.ok()) return {};
  return {info->version, info->lane_count};
}

pid_t Spawn(const std::vector<std::string>& args, const std::filesystem::path& log) {
  const pid_t pid = fork();
  if (pid == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    dup2(fd, 1);
    dup2(fd, 2);
    std::vector<std::string> copy = args;
    std::vector<char*> argv;
    for (std::string& a : copy) argv.push_back(a.data());
    argv.push_back(nullptr);
    execv(argv[0], argv.data());
    _exit(127);
  }
  return pid;
}

TEST(CrashE2E, CliIngestKilledAtRandomMomentsNeverLeavesAHalfWrittenMap) {
  const auto dir = MakeTempDir("crash_cli");
  const auto osm = dir / "grid.osm";
  WriteGridMap(osm);
  const auto store = dir / "maps.db";
  const std::vector<std::string> ingest = {LANERCNN_MAP_BIN, "ingest", "--db",      store.string(),
                                           "--map-id",       "grid",   osm.string()};
  // Two complete ingests: version 2, and how long replacing a version takes
  // here (longer than the first ingest: the old rows go too).
  double seconds = 0;
  int status = 0;
  for (int i = 0; i < 2; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    const pid_t pid = Spawn(ingest, dir / "complete.log");
    waitpid(pid, &status, 0);
    ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << Slurp(dir / "complete.log");
    seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  StoredMap before = CheckStore(store, "grid");
  ASSERT_EQ(before.version, 2);
  ASSERT_EQ(before.lanes, kLanes);

  std::mt19937 rng(20261213);
  // Up to twice the ingest's time: some kills land before the commit, some
  // after (both outcomes are checked).
  std::uniform_real_distribution<double> when(0.0, 2.0 * seconds);
  int killed_mid_ingest = 0;
  for (int round = 0; round < 8; ++round) {
    const pid_t pid = Spawn(ingest, dir / "round.log");
    std::this_thread::sleep_for(std::chrono::duration<double>(when(rng)));
    kill(pid, SIGKILL);
    waitpid(pid, &status, 0);
    if (WIFSIGNALED(status)) ++killed_mid_ingest;
    const StoredMap after = CheckStore(store, "grid");
    EXPECT_TRUE(after.version == before.version || after.version == before.version + 1)
        << "round " << round << ": version " << after.version << " after " << before.version;
    EXPECT_EQ(after.lanes, kLanes) << "round " << round;
    before = after;
  }
  EXPECT_GT(killed_mid_ingest, 0) << "no kill landed before the ingest finished";
  EXPECT_GT(before.version, 2) << "no kill landed after a commit";
  std::printf("  a re-ingest takes %.2f s; %d of 8 kills landed mid-ingest; final version %lld\n",
              seconds, killed_mid_ingest, static_cast<long long>(before.version));
}

TEST(CrashE2E, AFullDiskFailsTheIngestClearlyAndLeavesTheStoreAsItWas) {
  const auto dir = MakeTempDir("crash_full");
  const auto osm = dir / "grid.osm";
  WriteGridMap(osm);
  const auto store = dir / "maps.db";
  const std::string map_tool = LANERCNN_MAP_BIN;
  ASSERT_EQ(Sh(map_tool + " ingest --db " + store.string() + " " +
               SourcePath("data/demo_intersection.osm").string()),
            0);
  // A file-size limit of 2 MiB stands in for a full disk: the grid map needs
  // more. SIGXFSZ is ignored so that the write fails with EFBIG instead of
  // killing the process (ignored signals survive exec).
  std::string out;
  const int rc = Sh("bash -c 'ulimit -f 2048; trap \"\" XFSZ; exec " + map_tool + " ingest --db " +
                        store.string() + " --map-id grid " + osm.string() + " 2>&1'",
                    &out);
  EXPECT_EQ(rc, 1) << out;
  EXPECT_NE(out.find("could not be written"), std::string::npos) << out;
  EXPECT_NE(out.find("rolled back"), std::string::npos) << out;
  // Unchanged: the demo map only, and the store validates.
  EXPECT_EQ(CheckStore(store, "grid").version, -1);
  const StoredMap demo = CheckStore(store, "demo_intersection");
  EXPECT_EQ(demo.version, 1);
  EXPECT_EQ(demo.lanes, 20);
}

// A store on read-only media: writes fail naming the cause, reads work (the
// store opens as immutable), a writable server refuses to start and a
// --read-only one serves. The mount is a read-only bind in a private mount
// namespace (unshare -m), which needs CAP_SYS_ADMIN; without it the test skips.
TEST(CrashE2E, AReadOnlyDiskRefusesWritesClearlyAndStillServesReads) {
  if (Sh("unshare -m true") != 0) {
    GTEST_SKIP() << "unshare -m is not permitted here (needs CAP_SYS_ADMIN): "
                    "cannot mount a read-only folder";
  }
  const auto dir = MakeTempDir("crash_readonly");
  const auto store = dir / "maps.db";
  const std::string map_tool = LANERCNN_MAP_BIN;
  const std::string demo = SourcePath("data/demo_intersection.osm").string();
  ASSERT_EQ(Sh(map_tool + " ingest --db " + store.string() + " " + demo), 0);
  const std::string weights = (dir / "w.safetensors").string();
  WriteWeights(weights);
  const std::string ro_log = (MakeTempDir("crash_readonly_log") / "server.log").string();
  const std::string server = std::string(LANERCNN_SERVER_BIN) + " --store " + store.string() +
                             " --weights " + weights + " --listen 127.0.0.1:0";
  // Inside the namespace: each step prints a marker line and its exit code.
  const std::string script =
      "mount --bind -o ro " + dir.string() + " " + dir.string() + " || exit 99\n" +
      map_tool + " ingest --db " + store.string() + " --map-id other " + demo + " 2>&1\n" +
      "echo ingest_rc=$?\n" + map_tool + " list --db " + store.string() + " 2>&1\n" +
      "echo list_rc=$?\n" + map_tool + " validate --db " + store.string() + " 2>&1\n" +
      "echo validate_rc=$?\n" + server + " 2>&1\n" + "echo server_rc=$?\n" + server +
      " --read-only > " + ro_log +
      " 2>&1 & pid=$!\n" +
      "for i in $(seq 1 600); do grep -q 'event=listening' " + ro_log +
      " && break; sleep 0.1; done\n" +
      "address=$(sed -n 's/.*event=listening address=\\([0-9.:]*\\).*/\\1/p' " + ro_log +
      ")\n" + LANERCNN_CLIENT_BIN +
      " --server \"$address\" health --wait 60\n" + LANERCNN_CLIENT_BIN +
      " --server \"$address\" predict " +
      SourcePath("client/examples/demo_intersection_scene.json").string() +
      " > /dev/null\necho predict_rc=$?\nkill $pid; wait $pid\n";
  const auto script_path = dir / "readonly.sh";
  {
    std::ofstream f(script_path);
    f << script;
  }
  std::string out;
  Sh("unshare -m sh " + script_path.string(), &out);
  EXPECT_NE(out.find("ingest_rc=1"), std::string::npos) << out;
  EXPECT_NE(out.find("is on a read-only file system, so it cannot be written"), std::string::npos)
      << out;
  EXPECT_NE(out.find("list_rc=0"), std::string::npos) << out;
  EXPECT_NE(out.find("demo_intersection"), std::string::npos) << out;
  EXPECT_NE(out.find("validate_rc=0"), std::string::npos) << out;
  EXPECT_NE(out.find("server_rc=1"), std::string::npos) << out;
  EXPECT_NE(out.find("predict_rc=0"), std::string::npos) << out;
  // Outside the namespace the store is as it was.
  EXPECT_EQ(CheckStore(store, "other").version, -1);
  EXPECT_EQ(CheckStore(store, "demo_intersection").version, 1);
}

TEST(CrashE2E, ServerKilledDuringIngestMapRestartsAndServesTheMap) {
  const auto dir = MakeTempDir("crash_rpc");
  const auto osm = dir / "grid.osm";
  WriteGridMap(osm);
  const auto store = dir / "maps.db";
  const std::string weights = (dir / "w.safetensors").string();
  WriteWeights(weights);
  const std::vector<std::string> args = {
      "--listen", "127.0.0.1:0", "--store", store.string(),     "--weights",
      weights,    "--workers",   "1",       "--engine-threads", "1"};
  StoredMap before;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> when(0.0, 3.0);
  for (int round = 0; round < 4; ++round) {
    {
      // A log per round: the previous server's log names its old port.
      const auto round_dir = dir / ("round" + std::to_string(round));
      std::filesystem::create_directories(round_dir);
      ServerProcess server(round_dir, args);
      const std::string address = server.WaitForAddress();
      ASSERT_FALSE(address.empty());
      client::ClientOptions options;
      options.target = address;
      options.timeout_seconds = 120;
      client::Client c(options);
      for (int i = 0; i < 12000; ++i) {  // Until warmed up (SERVING).
        auto h = c.CheckHealth();
        if (h.ok() && h.value == client::Health::kServing) break;
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
      }
      if (round > 0) {
        // The restarted server serves what the store holds.
        auto got = c.GetMap("grid");
        ASSERT_TRUE(got.ok()) << got.error.ToString();
        EXPECT_EQ(got.value.version(), before.version);
        v1::QueryLanesRequest q;
        q.set_map_id("grid");
        q.mutable_circle()->mutable_center()->set_x(0);  // The frame's origin: the map's centre.
        q.mutable_circle()->mutable_center()->set_y(0);
        q.mutable_circle()->set_radius(50);
        auto lanes = c.QueryAllLanes(q);
        ASSERT_TRUE(lanes.ok()) << lanes.error.ToString();
        EXPECT_FALSE(lanes.value.empty());
      }
      if (round == 0) {  // A complete upload first: later kills hit a re-ingest.
        auto done = c.IngestMapFile(osm.string(), "grid");
        ASSERT_TRUE(done.ok()) << done.error.ToString();
        before.version = done.value.version();
      }
      std::thread upload([&c, &osm] { (void)c.IngestMapFile(osm.string(), "grid"); });
      std::this_thread::sleep_for(std::chrono::duration<double>(when(rng)));
      server.Signal(SIGKILL);
      server.Wait();
      upload.join();  // The call fails (UNAVAILABLE) or finished first.
    }
    const StoredMap after = CheckStore(store, "grid");
    EXPECT_EQ(after.lanes, kLanes) << "round " << round;
    EXPECT_TRUE(after.version == before.version ||
                after.version == std::max<int64_t>(1, before.version + 1))
        << "round " << round << ": version " << after.version << " after " << before.version;
    before = after;
  }
  std::printf("  final version after 4 killed servers: %lld\n",
              static_cast<long long>(before.version));
}

}  // namespace
}  // namespace lanercnn::testing
