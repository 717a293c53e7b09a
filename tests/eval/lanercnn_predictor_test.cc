#include "lanercnn/eval/lanercnn_predictor.h"

#include <cmath>

#include "gtest/gtest.h"
#include "model/model_test_scene.h"

namespace lanercnn::eval {
namespace {

TEST(LaneRcnnPredictorTest, ReadsOnlyThePastAndForecastsEveryTarget) {
  auto store = lanercnn::testing::StoreWithMovedMap({}, "lanercnn_predictor");
  input::Window window = lanercnn::testing::MovedScene({});
  // A plausible future for every actor: the predictor must not look at it.
  for (input::WindowTrack& t : window.tracks) {
    for (int i = 20; i < 50; ++i) t.steps[i] = {true, 1e3 + i, -1e3, 0.0, std::nullopt, std::nullopt};
  }
  auto predictor = MakeRandomLaneRcnnPredictor(3);
  mapdb::StoreRegionSource regions(*store);
  PredictionContext context;
  context.regions = &regions;
  auto full = predictor->Predict(window, context);
  ASSERT_TRUE(full.ok()) << full.status();
  auto past = predictor->Predict(PastOnly(window), context);
  ASSERT_TRUE(past.ok()) << past.status();
  ASSERT_EQ(full->size(), window.target_indices.size());
  for (size_t i = 0; i < full->size(); ++i) {
    EXPECT_TRUE(ValidatePrediction((*full)[i], 30).ok());
    EXPECT_EQ((*full)[i].modes, (*past)[i].modes) << "target " << i;
  }
  EXPECT_EQ(predictor->stats().windows, 2);
  EXPECT_EQ(predictor->stats().targets, 10);
  EXPECT_EQ(predictor->stats().fallback_targets, 2) << "\"far\" is off the map";
  EXPECT_EQ((*full)[3].modes.size(), 1u);
  EXPECT_EQ((*full)[0].modes.size(), 6u);

  // Each map-based mode says where its end point was made; the kinematic
  // fallback has no goal.
  EXPECT_TRUE((*full)[3].stages.empty());
  ASSERT_EQ((*full)[0].stages.size(), 6u);
  bool residual_moved = false, refinement_moved = false;
  for (size_t m = 0; m < 6; ++m) {
    const GoalStages& g = (*full)[0].stages[m];
    const mapdb::Point2& end = (*full)[0].modes[m].back();
    for (double v : {g.anchor.x, g.anchor.y, g.goal.x, g.goal.y, g.proposal_end.x,
                     g.proposal_end.y}) {
      EXPECT_TRUE(std::isfinite(v));
    }
    residual_moved |= std::hypot(g.goal.x - g.anchor.x, g.goal.y - g.anchor.y) > 1e-6;
    refinement_moved |= std::hypot(end.x - g.proposal_end.x, end.y - g.proposal_end.y) > 1e-6;
  }
  EXPECT_TRUE(residual_moved);
  EXPECT_TRUE(refinement_moved);

  context.num_modes = 2;
  auto two = predictor->Predict(window, context);
  ASSERT_TRUE(two.ok());
  EXPECT_EQ((*two)[0].modes.size(), 2u);
}

TEST(LaneRcnnPredictorTest, ExplainsWhatItNeeds) {
  auto predictor = MakeRandomLaneRcnnPredictor(3);
  const input::Window window = lanercnn::testing::MovedScene({});
  EXPECT_EQ(predictor->Predict(window, {}).status().code(), absl::StatusCode::kFailedPrecondition);
  auto store = lanercnn::testing::StoreWithMovedMap({}, "lanercnn_predictor_short");
  mapdb::StoreRegionSource regions(*store);
  PredictionContext context;
  context.regions = &regions;
  // 1 s of history (the INTERACTION benchmark's) is forecast: the model's
  // older steps count as unobserved.
  auto short_past = predictor->Predict(input::WithPastSteps(window, 10), context);
  ASSERT_TRUE(short_past.ok()) << short_past.status();
  EXPECT_EQ(short_past->size(), window.target_indices.size());
  input::Window long_future = window;
  long_future.future_steps = 40;
  auto r = predictor->Predict(long_future, context);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("30 future"), std::string::npos) << r.status();
  EXPECT_FALSE(MakeLaneRcnnPredictor("/nonexistent/weights.safetensors").ok());
}

}  // namespace
}  // namespace lanercnn::eval
