#include "manoeuvre.h"

#include <cmath>
#include <functional>
#include <numbers>

#include "gtest/gtest.h"

namespace lanercnn::eval {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr int kPast = 20;
constexpr int kFuture = 30;
constexpr double kDt = 0.1;

// A one-track window whose position at time t (seconds, 0 = present) is
// `path(t)`; `heading` is recorded at every step when given.
input::Window WindowOf(const std::function<std::pair<double, double>(double)>& path,
                        std::optional<double> heading = std::nullopt) {
  input::Window w;
  w.id = "test@19";
  w.past_steps = kPast;
  w.future_steps = kFuture;
  w.dt = kDt;
  input::WindowTrack t;
  t.id = "1";
  for (int i = 0; i < kPast + kFuture; ++i) {
    const auto [x, y] = path((i - (kPast - 1)) * kDt);
    t.steps.push_back({true, x, y, heading, std::nullopt, std::nullopt});
  }
  w.tracks.push_back(t);
  w.target_indices = {0};
  return w;
}

Manoeuvre Classify(const input::Window& w) { return ClassifyManoeuvre(w, w.tracks[0]); }

// Drives at 8 m/s along heading h0 and, from the present on, turns at a
// constant rate so that the heading has changed by `turn` after 3 s.
std::pair<double, double> Arc(double t, double h0, double turn) {
  const double v = 8.0;
  if (t <= 0 || turn == 0) return {v * t * std::cos(h0), v * t * std::sin(h0)};
  const double rate = turn / 3.0;
  const double r = v / rate;
  const double h = h0 + rate * t;
  return {r * (std::sin(h) - std::sin(h0)), -r * (std::cos(h) - std::cos(h0))};
}

TEST(ManoeuvreTest, NamesAreStable) {
  EXPECT_EQ(ManoeuvreName(Manoeuvre::kStationary), "stationary");
  EXPECT_EQ(ManoeuvreName(Manoeuvre::kStraight), "straight");
  EXPECT_EQ(ManoeuvreName(Manoeuvre::kLeftTurn), "left turn");
  EXPECT_EQ(ManoeuvreName(Manoeuvre::kRightTurn), "right turn");
}

TEST(ManoeuvreTest, TurnsAreCountedFromTheHeadingChange) {
  EXPECT_EQ(Classify(WindowOf([](double t) { return Arc(t, 0.3, 0.0); })), Manoeuvre::kStraight);
  EXPECT_EQ(Classify(WindowOf([](double t) { return Arc(t, 0.3, kPi / 2); })),
            Manoeuvre::kLeftTurn);
  EXPECT_EQ(Classify(WindowOf([](double t) { return Arc(t, 0.3, -kPi / 2); })),
            Manoeuvre::kRightTurn);
  // A gentle bend (a curved road, a lane change) stays straight.
  EXPECT_EQ(Classify(WindowOf([](double t) { return Arc(t, 0.3, 0.25); })), Manoeuvre::kStraight);
  EXPECT_EQ(Classify(WindowOf([](double t) { return Arc(t, 0.3, -0.25); })), Manoeuvre::kStraight);
}

TEST(ManoeuvreTest, HeadingsWrapAroundPi) {
  // Westbound (heading pi) turning 60 degrees counter-clockwise ends at
  // heading -2pi/3: a left turn, not a 300-degree right one.
  EXPECT_EQ(Classify(WindowOf([](double t) { return Arc(t, kPi, kPi / 3); })),
            Manoeuvre::kLeftTurn);
  EXPECT_EQ(Classify(WindowOf([](double t) { return Arc(t, -kPi + 0.01, -kPi / 3); })),
            Manoeuvre::kRightTurn);
}

TEST(ManoeuvreTest, LittleTravelIsStationary) {
  EXPECT_EQ(Classify(WindowOf([](double) { return std::pair{5.0, 5.0}; })),
            Manoeuvre::kStationary);
  // About 1.4 m of path in 3 s with a sharp hook: still stationary.
  EXPECT_EQ(Classify(WindowOf([](double t) {
              return t <= 0 ? std::pair{0.0, 0.0}
                            : std::pair{0.4 * t, t > 2 ? 0.5 * (t - 2) : 0.0};
            })),
            Manoeuvre::kStationary);
}

TEST(ManoeuvreTest, AnActorStartingFromRestUsesItsRecordedHeadingOrItsFirstMove) {
  // Waits until the present, then pulls away north-east and turns right to east.
  auto pull_away = [](double t) {
    if (t <= 0) return std::pair{0.0, 0.0};
    return Arc(t, kPi / 2, -kPi / 2);
  };
  // Recorded heading north: the change to east is a right turn.
  EXPECT_EQ(Classify(WindowOf(pull_away, kPi / 2)), Manoeuvre::kRightTurn);
  // No recorded heading: the first metre of the future gives the start
  // direction (still close to north).
  EXPECT_EQ(Classify(WindowOf(pull_away)), Manoeuvre::kRightTurn);
  // A recorded heading that disagrees with an observed past motion loses:
  // the actor drove north, whatever the (noisy) heading field says.
  EXPECT_EQ(Classify(WindowOf([](double t) { return Arc(t, kPi / 2, -kPi / 2); }, 0.0)),
            Manoeuvre::kRightTurn);
}

}  // namespace
}  // namespace lanercnn::eval
