#include "lanercnn/model/features.h"

#include <cmath>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "lanercnn/mapdb/map_store.h"
#include "mapdb/test_maps.h"
#include "test_support.h"

namespace lanercnn::model {
namespace {

// The small test map moved by a rigid motion (rotation `angle`, then shift).
mapdb::LaneGraph Moved(double angle, double tx, double ty) {
  mapdb::LaneGraph g = lanercnn::testing::MakeSmallGraph();
  const double c = std::cos(angle), s = std::sin(angle);
  for (mapdb::Lane& lane : g.lanes) {
    for (mapdb::Point2& p : lane.centerline) p = {c * p.x - s * p.y + tx, s * p.x + c * p.y + ty};
  }
  return g;
}

// A window with one target driving east on lane a at 5 m/s, moved likewise.
input::Window MovedWindow(double angle, double tx, double ty) {
  input::Window w;
  w.id = "w@1.9";
  w.map_id = "m";
  w.past_steps = 20;
  w.future_steps = 30;
  input::WindowTrack t;
  t.id = "car";
  t.type = input::ActorType::kVehicle;
  t.steps.resize(50);
  const double c = std::cos(angle), s = std::sin(angle);
  for (int i = 0; i < 20; ++i) {
    const double x = -1.0 + 0.25 * i, y = 0.3;
    t.steps[i] = {true, c * x - s * y + tx, s * x + c * y + ty, angle, std::nullopt, std::nullopt};
  }
  t.steps[7].valid = false;  // a missing step: displacements 6 and 7 become zero
  w.tracks.push_back(t);
  w.target_indices = {0};
  return w;
}

struct Built {
  std::unique_ptr<mapdb::MapStore> store;
  std::unique_ptr<mapdb::RegionGraph> region;
  LaneRoi roi;
  Eigen::MatrixXf features;
};

Built Build(double angle, double tx, double ty) {
  Built b;
  const auto dir = lanercnn::testing::MakeTempDir("features_test");
  b.store = std::move(*mapdb::MapStore::Open((dir / "m.db").string()));
  mapdb::IngestRequest req;
  req.map_id = "m";
  req.source_name = "m";
  EXPECT_TRUE(b.store->Ingest(req, Moved(angle, tx, ty)).ok());
  const input::Window w = MovedWindow(angle, tx, ty);
  ActorHistory h;
  for (int i = 0; i < 20; ++i) {
    if (w.tracks[0].steps[i].valid) h.positions.push_back({w.tracks[0].steps[i].x, w.tracks[0].steps[i].y});
  }
  h.present_heading = angle;
  h.speed_mps = 2.5;
  auto region = b.store->LoadRegion("m", SuggestedRegion(h, {}));
  EXPECT_TRUE(region.ok()) << region.status();
  b.region = std::make_unique<mapdb::RegionGraph>(std::move(*region));
  auto roi = LaneRoiBuilder(*b.region).Build(h, {});
  EXPECT_TRUE(roi.ok()) << roi.status();
  b.roi = *roi;
  auto f = NodeFeatures(*b.region, b.roi, w, w.tracks[0]);
  EXPECT_TRUE(f.ok()) << f.status();
  b.features = *f;
  return b;
}

TEST(NodeFeaturesTest, LayoutValuesAndClamp) {
  const Built b = Build(0.0, 0.0, 0.0);
  ASSERT_EQ(b.features.cols(), NodeFeatureDim({}));
  ASSERT_EQ(b.features.cols(), 11 + 4 * 19);
  ASSERT_EQ(b.features.rows(), b.roi.size());
  int near = 0;
  for (int k = 0; k < b.roi.size(); ++k) {
    const mapdb::RegionSegment& seg = b.region->segments()[b.roi.nodes[k]];
    const std::string& lane = b.region->lanes()[seg.lane].source_id;
    // The actor's present is (3.75, 0.3) heading east.
    EXPECT_NEAR(b.features(k, 0), seg.center.x - 3.75, 1e-5);
    EXPECT_NEAR(b.features(k, 1), seg.center.y - 0.3, 1e-5);
    if (lane == "a" || lane == "b") {
      EXPECT_NEAR(b.features(k, 2), 1.0, 1e-6);
      EXPECT_NEAR(b.features(k, 4), 0.0, 1e-6) << "straight lane";
    }
    if (lane == "e") {
      EXPECT_EQ(b.features(k, 5), 1.f) << "e turns left";
    }
    const bool within = std::hypot(seg.center.x - 3.75, seg.center.y - 0.3) <= 5.0;
    EXPECT_EQ(b.features(k, 10), within ? 1.f : 0.f);
    if (!within) {
      EXPECT_TRUE(b.features.row(k).tail(76).isZero()) << "clamped beyond 5 m";
      continue;
    }
    ++near;
    // Displacement 0: from (-1, 0.3) by (0.25, 0); in a's node frame (east).
    if (lane == "a") {
      EXPECT_NEAR(b.features(k, 11), -1.0 - seg.center.x, 1e-5);
      EXPECT_NEAR(b.features(k, 12), 0.3, 1e-5);
      EXPECT_NEAR(b.features(k, 13), 0.25, 1e-6);
      EXPECT_NEAR(b.features(k, 14), 0.0, 1e-6);
    }
    // Step 7 is missing: displacements 6 (6->7) and 7 (7->8) are zero.
    for (int col = 11 + 4 * 6; col < 11 + 4 * 8; ++col) EXPECT_EQ(b.features(k, col), 0.f);
    EXPECT_NE(b.features(k, 11 + 4 * 8 + 2), 0.f);
  }
  EXPECT_GT(near, 5);
}

TEST(NodeFeaturesTest, InvariantToARigidMotionOfTheScene) {
  const Built a = Build(0.0, 0.0, 0.0);
  const Built b = Build(2.1, 4312.5, -877.25);
  ASSERT_EQ(a.roi.size(), b.roi.size());
  ASSERT_EQ(a.features.rows(), b.features.rows());
  // A plain loop: Eigen's vectorised maxCoeff trips a GCC 12 AVX-512 false warning.
  float worst = 0.f;
  for (int r = 0; r < a.features.rows(); ++r)
    for (int c = 0; c < a.features.cols(); ++c)
      worst = std::max(worst, std::abs(a.features(r, c) - b.features(r, c)));
  EXPECT_LT(worst, 2e-4f);
}

TEST(NodeFeaturesTest, RejectsBadInput) {
  const Built b = Build(0.0, 0.0, 0.0);
  input::Window w = MovedWindow(0.0, 0, 0);
  w.tracks[0].steps[19].valid = false;
  EXPECT_EQ(NodeFeatures(*b.region, b.roi, w, w.tracks[0]).status().code(),
            absl::StatusCode::kInvalidArgument);
  const input::Window ok = MovedWindow(0.0, 0, 0);
  EXPECT_FALSE(NodeFeatures(*b.region, b.roi, ok, ok.tracks[0], {.past_steps = 30}).ok());
}

}  // namespace
}  // namespace lanercnn::model
