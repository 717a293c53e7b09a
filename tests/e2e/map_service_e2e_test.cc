// End to end: MapService through the client library — ingest (plain and
// gzip), list, info, lanes with paging, delete with expected versions, bad
// uploads, bearer-token auth and read-only replicas.
#include <atomic>
#include <future>
#include <thread>

#include "e2e/e2e_support.h"
#include "e2e/process_support.h"
#include "lanercnn/base/gzip.h"

namespace lanercnn::testing {
namespace {

using base::Gzip;

// The demo map's lanes within 2 m of car-east's lane (-40, -1.5).
v1::QueryLanesRequest NearCarEast() {
  v1::QueryLanesRequest q;
  q.set_map_id("demo_intersection");
  q.mutable_circle()->mutable_center()->set_x(-40);
  q.mutable_circle()->mutable_center()->set_y(-1.5);
  q.mutable_circle()->set_radius(2.0);
  return q;
}

TEST(MapServiceE2E, IngestListInfoLanesDelete) {
  const auto dir = MakeTempDir("maps_e2e");
  auto ts = StartTestServer(TestConfig(dir), dir);
  ASSERT_NE(ts, nullptr);
  client::Client& c = *ts->client;

  auto first = c.IngestMapFile(DemoMapPath());
  ASSERT_TRUE(first.ok()) << first.error.ToString();
  EXPECT_EQ(first.value.map_id(), "demo_intersection");
  EXPECT_EQ(first.value.version(), 1);
  EXPECT_EQ(first.value.previous_version(), 0);
  EXPECT_EQ(first.value.format(), v1::MAP_FORMAT_LANELET2_OSM);
  EXPECT_EQ(first.value.lane_count(), 20);
  EXPECT_EQ(first.value.segment_count(), 684);
  EXPECT_EQ(first.value.sha256().size(), 64u);
  EXPECT_GT(first.value.map().stats().total_lane_length(), 600.0);

  // The same file gzip-compressed under another id.
  const std::string gz = Gzip(ReadTextFile(DemoMapPath()));
  auto second = c.IngestMap(UploadHeader("demo_gz", "demo_intersection.osm.gz"), gz);
  ASSERT_TRUE(second.ok()) << second.error.ToString();
  EXPECT_EQ(second.value.lane_count(), 20);
  EXPECT_EQ(second.value.uploaded_bytes(), static_cast<int64_t>(gz.size()));

  auto list = c.ListMaps(1);
  ASSERT_TRUE(list.ok()) << list.error.ToString();
  ASSERT_EQ(list.value.maps_size(), 1);
  EXPECT_EQ(list.value.maps(0).map_id(), "demo_gz");  // Byte order: '_g' < '_i'.
  ASSERT_FALSE(list.value.next_page_token().empty());
  auto page2 = c.ListMaps(1, list.value.next_page_token());
  ASSERT_TRUE(page2.ok());
  ASSERT_EQ(page2.value.maps_size(), 1);
  EXPECT_EQ(page2.value.maps(0).map_id(), "demo_intersection");
  EXPECT_TRUE(page2.value.next_page_token().empty());
  EXPECT_EQ(c.ListMaps(0, "garbage").error.code, grpc::StatusCode::INVALID_ARGUMENT);

  auto info = c.GetMap("demo_intersection");
  ASSERT_TRUE(info.ok());
  EXPECT_EQ(info.value.frame().kind(), v1::MAP_FRAME_KIND_UTM);
  EXPECT_EQ(info.value.frame().utm_zone(), 32);
  EXPECT_NEAR(info.value.bounds().min_x(), -70.0, 0.5);
  EXPECT_TRUE(info.value.has_ingest_time());
  EXPECT_EQ(c.GetMap("nope").error.code, grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(c.GetMap("bad id!").error.code, grpc::StatusCode::INVALID_ARGUMENT);

  // Lanes near the intersection centre, nearest first, and a paged box.
  v1::QueryLanesRequest q = NearCarEast();
  auto near = c.QueryLanes(q);
  ASSERT_TRUE(near.ok()) << near.error.ToString();
  ASSERT_GE(near.value.lanes_size(), 1);
  EXPECT_LT(near.value.lanes(0).distance(), 0.5);
  EXPECT_GE(near.value.lanes(0).centerline_size(), 2);
  for (int i = 1; i < near.value.lanes_size(); ++i) {
    EXPECT_GE(near.value.lanes(i).distance(), near.value.lanes(i - 1).distance());
  }
  v1::QueryLanesRequest box;
  box.set_map_id("demo_intersection");
  box.mutable_bbox()->set_min_x(-100);
  box.mutable_bbox()->set_min_y(-100);
  box.mutable_bbox()->set_max_x(100);
  box.mutable_bbox()->set_max_y(100);
  box.set_max_results(7);
  auto all = c.QueryAllLanes(box);
  ASSERT_TRUE(all.ok()) << all.error.ToString();
  EXPECT_EQ(all.value.size(), 20u);
  int successors = 0;
  for (const auto& l : all.value) successors += l.successors_size();
  EXPECT_GT(successors, 0);
  auto page = c.QueryLanes(box);
  ASSERT_TRUE(page.ok());
  v1::QueryLanesRequest other = box;
  other.set_page_token(page.value.next_page_token());
  other.mutable_bbox()->set_max_x(50);
  EXPECT_EQ(c.QueryLanes(other).error.reason(), "ERROR_REASON_INVALID_PAGE_TOKEN");
  v1::QueryLanesRequest huge = q;
  huge.mutable_circle()->set_radius(5000);
  EXPECT_EQ(c.QueryLanes(huge).error.code, grpc::StatusCode::RESOURCE_EXHAUSTED);
  v1::QueryLanesRequest none;
  none.set_map_id("demo_intersection");
  EXPECT_EQ(c.QueryLanes(none).error.code, grpc::StatusCode::INVALID_ARGUMENT);

  // A page token keeps its map version while the store holds it (the newest
  // three), and dies once that version is pruned.
  ASSERT_TRUE(c.IngestMapFile(DemoMapPath()).ok());
  v1::QueryLanesRequest stale = box;
  stale.set_page_token(page.value.next_page_token());
  auto held = c.QueryLanes(stale);
  ASSERT_TRUE(held.ok()) << held.error.ToString();
  EXPECT_EQ(held.value.map_version(), 1);
  ASSERT_TRUE(c.IngestMapFile(DemoMapPath()).ok());
  auto fourth = c.IngestMapFile(DemoMapPath());
  ASSERT_TRUE(fourth.ok());
  ASSERT_EQ(fourth.value.pruned_versions_size(), 1);
  EXPECT_EQ(fourth.value.pruned_versions(0), 1);
  auto s = c.QueryLanes(stale);
  EXPECT_EQ(s.error.code, grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_EQ(s.error.reason(), "ERROR_REASON_MAP_VERSION_UNAVAILABLE");
  EXPECT_EQ(s.error.metadata("held_versions"), "4,3,2");

  // Optimistic concurrency.
  auto conflict = c.DeleteMap("demo_intersection", 1);
  EXPECT_EQ(conflict.error.code, grpc::StatusCode::ABORTED);
  EXPECT_EQ(conflict.error.reason(), "ERROR_REASON_VERSION_CONFLICT");
  v1::IngestMapHeader must_be_new = UploadHeader("demo_intersection", "demo_intersection.osm");
  must_be_new.set_expected_version(0);
  EXPECT_EQ(c.IngestMap(must_be_new, ReadTextFile(DemoMapPath())).error.code, grpc::StatusCode::ABORTED);
  auto deleted = c.DeleteMap("demo_intersection", 4);
  ASSERT_TRUE(deleted.ok()) << deleted.error.ToString();
  EXPECT_EQ(deleted.value.deleted_version(), 4);
  EXPECT_EQ(deleted.value.deleted_versions_size(), 3);
  EXPECT_EQ(c.GetMap("demo_intersection").error.code, grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(c.DeleteMap("demo_intersection").error.code, grpc::StatusCode::NOT_FOUND);
  // Versions never repeat, even across a delete.
  auto again = c.IngestMapFile(DemoMapPath());
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again.value.version(), 5);
}

// A fleet pinned to a map release keeps getting forecasts on that release
// after newer ones are ingested, until the store prunes it.
TEST(MapServiceE2E, PinnedMapVersionsArePredictedOnTheirOwnMapUntilPruned) {
  const auto dir = MakeTempDir("map_versions_e2e");
  server::ServerConfig config = TestConfig(dir);
  config.keep_map_versions = 2;
  auto ts = StartTestServer(config, dir);
  ASSERT_NE(ts, nullptr);
  client::Client& c = *ts->client;
  auto status = c.GetServerStatus();
  ASSERT_TRUE(status.ok());
  EXPECT_EQ(status.value.keep_map_versions(), 2);

  // v1: the demo map. v2: the same file with its local origin 30 m further
  // north, so every lane is 30 m south of where it was in v1: car-east's
  // lane is gone from under it.
  ASSERT_EQ(IngestDemoMap(c), 1);
  auto v1_info = c.GetMap("demo_intersection");
  ASSERT_TRUE(v1_info.ok());
  v1::IngestMapHeader moved = UploadHeader("demo_intersection", "demo_intersection.osm");
  moved.mutable_options()->set_origin_lat(v1_info.value.frame().origin_lat() + 30.0 / 111'200);
  moved.mutable_options()->set_origin_lon(v1_info.value.frame().origin_lon());
  auto v2 = c.IngestMap(moved, ReadTextFile(DemoMapPath()));
  ASSERT_TRUE(v2.ok()) << v2.error.ToString();
  EXPECT_EQ(v2.value.version(), 2);
  EXPECT_EQ(v2.value.previous_version(), 1);
  EXPECT_EQ(v2.value.pruned_versions_size(), 0);
  auto versions = c.ListAllMapVersions("demo_intersection");
  ASSERT_TRUE(versions.ok()) << versions.error.ToString();
  ASSERT_EQ(versions.value.size(), 2u);
  EXPECT_EQ(versions.value[0].version(), 2);
  EXPECT_EQ(versions.value[1].version(), 1);
  auto pinned_info = c.GetMap("demo_intersection", 1);
  ASSERT_TRUE(pinned_info.ok());
  EXPECT_NEAR(pinned_info.value.bounds().min_y(), -70.0, 0.5);
  EXPECT_NEAR(c.GetMap("demo_intersection").value.bounds().min_y(), -100.0, 1.0);

  auto on = [](const v1::PredictResponse& r, const std::string& actor) {
    for (const auto& f : r.forecasts()) {
      if (f.actor_id() == actor) return std::string("forecast");
    }
    for (const auto& s : r.skipped_actors()) {
      if (s.actor_id() == actor) return v1::ForecastSkipReason_Name(s.reason());
    }
    return std::string("missing");
  };
  v1::PredictRequest request = DemoRequest();
  request.set_map_version(1);
  auto pinned_v1 = c.Predict(request);
  ASSERT_TRUE(pinned_v1.ok()) << pinned_v1.error.ToString();
  EXPECT_EQ(pinned_v1.value.map_version(), 1);
  EXPECT_EQ(on(pinned_v1.value, "car-east"), "forecast");
  request.set_map_version(2);
  auto pinned_v2 = c.Predict(request);
  ASSERT_TRUE(pinned_v2.ok()) << pinned_v2.error.ToString();
  EXPECT_EQ(pinned_v2.value.map_version(), 2);
  EXPECT_EQ(on(pinned_v2.value, "car-east"), "FORECAST_SKIP_REASON_OFF_MAP");
  auto latest = c.Predict(DemoRequest());
  ASSERT_TRUE(latest.ok());
  EXPECT_EQ(latest.value.map_version(), 2);
  // Lanes of the pinned version, too.
  v1::QueryLanesRequest q = NearCarEast();
  q.set_map_version(1);
  auto lanes_v1 = c.QueryLanes(q);
  ASSERT_TRUE(lanes_v1.ok()) << lanes_v1.error.ToString();
  EXPECT_GE(lanes_v1.value.lanes_size(), 1);
  q.set_map_version(2);
  EXPECT_EQ(c.QueryLanes(q).value.lanes_size(), 0);

  // v3 prunes v1: the pinned request now fails, naming what is held.
  auto v3 = c.IngestMapFile(DemoMapPath());
  ASSERT_TRUE(v3.ok());
  ASSERT_EQ(v3.value.pruned_versions_size(), 1);
  EXPECT_EQ(v3.value.pruned_versions(0), 1);
  request.set_map_version(1);
  auto pruned = c.Predict(request);
  EXPECT_EQ(pruned.error.code, grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_EQ(pruned.error.reason(), "ERROR_REASON_MAP_VERSION_UNAVAILABLE");
  EXPECT_EQ(pruned.error.metadata("held_versions"), "3,2");
  EXPECT_EQ(pruned.error.metadata("requested_version"), "1");
  auto gone = c.GetMap("demo_intersection", 1);
  EXPECT_EQ(gone.error.code, grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_EQ(gone.error.reason(), "ERROR_REASON_MAP_VERSION_UNAVAILABLE");
  request.set_map_version(2);
  auto still = c.Predict(request);
  ASSERT_TRUE(still.ok()) << still.error.ToString();
  EXPECT_EQ(on(still.value, "car-east"), "FORECAST_SKIP_REASON_OFF_MAP");

  // One version deleted: the other stays pinned-predictable.
  auto deleted = c.DeleteMap("demo_intersection", std::nullopt, 2);
  ASSERT_TRUE(deleted.ok()) << deleted.error.ToString();
  EXPECT_EQ(c.Predict(request).error.code, grpc::StatusCode::FAILED_PRECONDITION);
  request.set_map_version(3);
  EXPECT_TRUE(c.Predict(request).ok());
}

TEST(MapServiceE2E, BadUploadsAreRefusedAndLeaveTheStoreAlone) {
  const auto dir = MakeTempDir("maps_bad_e2e");
  server::ServerConfig config = TestConfig(dir);
  config.limits.max_map_bytes = 64 << 10;
  auto ts = StartTestServer(config, dir);
  ASSERT_NE(ts, nullptr);
  client::Client& c = *ts->client;
  const std::string osm = ReadTextFile(DemoMapPath());

  auto bad_id = c.IngestMap(UploadHeader("-bad", "x.osm"), osm);
  EXPECT_EQ(bad_id.error.code, grpc::StatusCode::INVALID_ARGUMENT);
  ASSERT_FALSE(bad_id.error.field_violations().empty());
  EXPECT_EQ(bad_id.error.field_violations()[0].field(), "header.map_id");

  v1::IngestMapHeader wrong_sha = UploadHeader("m", "m.osm");
  wrong_sha.set_sha256(std::string(64, '0'));
  auto sha = c.IngestMap(wrong_sha, osm);
  EXPECT_EQ(sha.error.code, grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(sha.error.reason(), "ERROR_REASON_UPLOAD_MISMATCH");

  v1::IngestMapHeader wrong_size = UploadHeader("m", "m.osm");
  wrong_size.set_total_size(static_cast<int64_t>(osm.size()) + 1);
  EXPECT_EQ(c.IngestMap(wrong_size, osm).error.reason(), "ERROR_REASON_UPLOAD_MISMATCH");

  const std::string broken = osm.substr(0, osm.size() / 2);
  auto parse = c.IngestMap(UploadHeader("m", "m.osm"), broken);
  EXPECT_EQ(parse.error.code, grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_EQ(parse.error.reason(), "ERROR_REASON_MAP_PARSE_ERROR");

  auto unknown = c.IngestMap(UploadHeader("m", "m.txt"), "hello, this is not a map");
  EXPECT_EQ(unknown.error.code, grpc::StatusCode::INVALID_ARGUMENT);
  ASSERT_FALSE(unknown.error.field_violations().empty());
  EXPECT_EQ(unknown.error.field_violations()[0].field(), "header.format");

  std::string big(100 << 10, ' ');
  auto over = c.IngestMap(UploadHeader("m", "m.osm"), big);
  EXPECT_EQ(over.error.code, grpc::StatusCode::RESOURCE_EXHAUSTED);
  ASSERT_TRUE(over.error.quota_failure().has_value());
  EXPECT_EQ(over.error.quota_failure()->violations(0).subject(), "max_map_bytes");

  // A gzip bomb: small upload, large after inflating.
  auto bomb = c.IngestMap(UploadHeader("m", "m.osm.gz"), Gzip(std::string(1 << 20, ' ')));
  EXPECT_EQ(bomb.error.code, grpc::StatusCode::RESOURCE_EXHAUSTED);

  auto list = c.ListAllMaps();
  ASSERT_TRUE(list.ok());
  EXPECT_TRUE(list.value.empty());
}

TEST(MapServiceE2E, WritesNeedTheBearerTokenAndReadOnlyRefusesThem) {
  const auto dir = MakeTempDir("auth_e2e");
  server::ServerConfig config = TestConfig(dir);
  config.auth_token = "s3cret-token";
  auto ts = StartTestServer(config, dir);
  ASSERT_NE(ts, nullptr);
  client::Client anonymous(ts->ClientOptionsFor(""));
  client::Client wrong(ts->ClientOptionsFor("not-the-token"));
  client::Client right(ts->ClientOptionsFor("s3cret-token"));

  auto a = anonymous.IngestMapFile(DemoMapPath());
  EXPECT_EQ(a.error.code, grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(a.error.reason(), "ERROR_REASON_AUTH_REQUIRED");
  EXPECT_EQ(wrong.IngestMapFile(DemoMapPath()).error.code, grpc::StatusCode::UNAUTHENTICATED);
  ASSERT_TRUE(right.IngestMapFile(DemoMapPath()).ok());
  // Reads need no token.
  EXPECT_TRUE(anonymous.GetMap("demo_intersection").ok());
  EXPECT_TRUE(anonymous.Predict(DemoRequest()).ok());
  EXPECT_EQ(wrong.DeleteMap("demo_intersection").error.code, grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(anonymous.ReloadModel().error.code, grpc::StatusCode::UNAUTHENTICATED);
  auto status = anonymous.GetServerStatus();
  ASSERT_TRUE(status.ok());
  EXPECT_TRUE(status.value.auth_required_for_writes());
  EXPECT_FALSE(status.value.read_only());
  ts.reset();

  // The same store served read-only: every write is PERMISSION_DENIED.
  server::ServerConfig ro = TestConfig(dir);
  ro.read_only = true;
  ro.auth_token = "s3cret-token";
  auto replica = StartTestServer(ro, dir);
  ASSERT_NE(replica, nullptr);
  client::Client admin(replica->ClientOptionsFor("s3cret-token"));
  auto denied = admin.IngestMapFile(DemoMapPath());
  EXPECT_EQ(denied.error.code, grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_EQ(denied.error.reason(), "ERROR_REASON_READ_ONLY");
  EXPECT_EQ(admin.DeleteMap("demo_intersection").error.code, grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_TRUE(admin.Predict(DemoRequest()).ok());
  EXPECT_TRUE(admin.GetServerStatus().value.read_only());
}

TEST(MapServiceE2E, PublishedReleasesReachNewReplicasAndNeverChangeUnderRunningOnes) {
  // Map delivery as the deployment does it: lanercnn-map publish writes a new
  // immutable release and re-points `current`; read-only replicas hold the
  // release they opened until they restart.
  const auto dir = MakeTempDir("snapshot_e2e");
  const std::string root = (dir / "maps").string();
  const std::string publish = std::string(LANERCNN_MAP_BIN) + " publish --keep 0 --root " + root;
  ASSERT_EQ(Sh(publish + " " + DemoMapPath()), 0);
  server::ServerConfig config = TestConfig(dir);
  config.store = root + "/current";
  config.read_only = true;
  auto old_replica = StartTestServer(config, dir);
  ASSERT_NE(old_replica, nullptr);
  auto before = old_replica->client->Predict(DemoRequest());
  ASSERT_TRUE(before.ok()) << before.error.ToString();
  EXPECT_EQ(before.value.map_version(), 1);

  // Re-ingest while it serves; --keep 0 even deletes the release it reads.
  ASSERT_EQ(Sh(publish + " " + DemoMapPath()), 0);
  std::vector<std::thread> callers;
  std::atomic<int> still_v1{0};
  for (int i = 0; i < 4; ++i) {
    callers.emplace_back([&] {
      auto r = old_replica->client->Predict(DemoRequest());
      if (r.ok() && r.value.map_version() == 1) ++still_v1;
    });
  }
  for (std::thread& t : callers) t.join();
  EXPECT_EQ(still_v1.load(), 4);
  auto info = old_replica->client->GetMap("demo_intersection");
  ASSERT_TRUE(info.ok()) << info.error.ToString();
  EXPECT_EQ(info.value.version(), 1);

  // A replica started now (a rollout) serves the new release.
  const auto dir2 = MakeTempDir("snapshot_e2e_new");
  server::ServerConfig config2 = config;
  config2.weights = (dir2 / "weights.safetensors").string();
  auto new_replica = StartTestServer(config2, dir2);
  ASSERT_NE(new_replica, nullptr);
  auto after = new_replica->client->Predict(DemoRequest());
  ASSERT_TRUE(after.ok()) << after.error.ToString();
  EXPECT_EQ(after.value.map_version(), 2);
  EXPECT_EQ(after.value.forecasts_size(), before.value.forecasts_size());
}


TEST(MapServiceE2E, ReadsAreAnsweredWhileEveryWriteWorkerIsBusy) {
  const auto dir = MakeTempDir("maps_e2e_reads_during_writes");
  server::ServerConfig config = TestConfig(dir);
  config.map_workers = 1;
  auto ts = StartTestServer(config, dir);
  ASSERT_NE(ts, nullptr);
  client::Client& c = *ts->client;
  ASSERT_TRUE(c.IngestMapFile(DemoMapPath()).ok());
  // The write pool's only worker is held, as a long ingest (a big or bombed
  // upload) would hold it; it is released only after the reads came back.
  std::promise<void> release;
  std::shared_future<void> released = release.get_future().share();
  std::promise<void> holding;
  ASSERT_TRUE(ts->server->core().map_pool().TrySubmit([released, &holding] {
    holding.set_value();
    released.wait();
  }));
  holding.get_future().wait();
  auto list = c.ListMaps(10);
  auto info = c.GetMap("demo_intersection");
  release.set_value();
  ASSERT_TRUE(list.ok()) << list.error.ToString();
  EXPECT_EQ(list.value.maps_size(), 1);
  EXPECT_TRUE(info.ok()) << info.error.ToString();
}

}  // namespace
}  // namespace lanercnn::testing
