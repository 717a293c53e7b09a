#include "manoeuvre.h"

#include <cmath>
#include <optional>

namespace lanercnn::eval {
namespace {

double Distance(const input::GridState& a, const input::GridState& b) {
  return std::hypot(b.x - a.x, b.y - a.y);
}

double Direction(const input::GridState& from, const input::GridState& to) {
  return std::atan2(to.y - from.y, to.x - from.x);
}

// Direction of travel into step `at`: from the latest earlier step at least
// `baseline` away (not before `first`).
std::optional<double> HeadingInto(const std::vector<input::GridState>& steps, int first, int at,
                                  double baseline) {
  for (int i = at - 1; i >= first; --i) {
    if (steps[i].valid && Distance(steps[i], steps[at]) >= baseline) {
      return Direction(steps[i], steps[at]);
    }
  }
  return std::nullopt;
}

// Direction of travel out of step `at`: to the earliest later step at least
// `baseline` away (not after `last`).
std::optional<double> HeadingOutOf(const std::vector<input::GridState>& steps, int at, int last,
                                   double baseline) {
  for (int i = at + 1; i <= last; ++i) {
    if (steps[i].valid && Distance(steps[at], steps[i]) >= baseline) {
      return Direction(steps[at], steps[i]);
    }
  }
  return std::nullopt;
}

double WrapToPi(double a) { return std::remainder(a, 2.0 * std::numbers::pi); }

}  // namespace

std::string_view ManoeuvreName(Manoeuvre manoeuvre) {
  switch (manoeuvre) {
    case Manoeuvre::kStationary: return "stationary";
    case Manoeuvre::kStraight: return "straight";
    case Manoeuvre::kLeftTurn: return "left turn";
    case Manoeuvre::kRightTurn: return "right turn";
  }
  return "unknown";
}

Manoeuvre ClassifyManoeuvre(const input::Window& window, const input::WindowTrack& target,
                            const ManoeuvreOptions& options) {
  const std::vector<input::GridState>& s = target.steps;
  const int present = window.past_steps - 1;
  const int end = static_cast<int>(s.size()) - 1;
  double travel = 0.0;
  for (int i = present + 1; i <= end; ++i) {
    if (s[i].valid && s[i - 1].valid) travel += Distance(s[i - 1], s[i]);
  }
  if (travel < options.min_travel_m) return Manoeuvre::kStationary;

  // The present heading: from the past when the actor moved there, else the
  // recorded heading, else the start of its future path.
  std::optional<double> start = HeadingInto(s, 0, present, options.heading_baseline_m);
  if (!start) start = s[present].heading;
  if (!start) start = HeadingOutOf(s, present, end, options.heading_baseline_m);
  std::optional<double> finish = HeadingInto(s, present, end, options.heading_baseline_m);
  // Either is missing only for a path that never gets `heading_baseline_m`
  // from its start or end (a loop back onto itself): no turn to speak of.
  if (!start || !finish) return Manoeuvre::kStraight;
  const double change = WrapToPi(*finish - *start);
  if (change >= options.turn_rad) return Manoeuvre::kLeftTurn;
  if (change <= -options.turn_rad) return Manoeuvre::kRightTurn;
  return Manoeuvre::kStraight;
}

}  // namespace lanercnn::eval
