// CommonRoad scenario reader: the dynamic obstacles of a CommonRoad XML
// scenario (schemas 2018b and 2020a) -> Scene (see docs/scenes.md,
// "### CommonRoad"). The lanelet network of the same file is the map and is
// read by mapdb's CommonRoad importer, not here.
#include <pugixml.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <exception>
#include <numbers>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_set>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_format.h"
#include "lanercnn/base/numbers.h"
#include "lanercnn/mapdb/file_io.h"
#include "lanercnn/scenes/readers.h"
#include "lanercnn/scenes/scene.h"

namespace lanercnn::scenes {
namespace {

// The rate every scene is served and trained at; coarser sources are
// resampled up to it.
constexpr double kTargetDt = 0.1;
// Same tolerance as NormaliseScene's "same time": two steps closer than this
// are one step.
constexpr double kTimeTolerance = 1e-3;

bool Is(const pugi::xml_node& n, const char* name) { return std::strcmp(n.name(), name) == 0; }


// NaN and inf parse (from_chars accepts them) so that NormaliseScene, not
// the parser, counts them as non-finite; only text that is not a number at
// all fails here.
bool ParseNumber(std::string_view s, double& out) {
  s = base::TrimWhitespace(s);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return false;
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
  return ec == std::errc() && ptr == s.data() + s.size();
}

// Wraps to (-pi, pi].
double WrapAngle(double a) {
  a = std::remainder(a, 2 * std::numbers::pi);
  if (a <= -std::numbers::pi) a += 2 * std::numbers::pi;
  return a;
}

// What an obstacle's <type> means for us.
struct TypeInfo {
  input::ActorType type = input::ActorType::kUnknown;
  bool known = false;        // A CommonRoad obstacle type (else counted in unknown_types).
  bool is_static = false;    // Never moves: not an actor even inside <dynamicObstacle>.
};

// The obstacle types of the 2018b/2020a schemas. "train" and "unknown" are
// real CommonRoad types we have no class for: kUnknown, but not counted as
// strings we failed to understand.
TypeInfo CommonRoadType(std::string_view s) {
  if (s == "car" || s == "taxi" || s == "priorityVehicle") return {input::ActorType::kVehicle, true, false};
  if (s == "truck") return {input::ActorType::kTruck, true, false};
  if (s == "bus") return {input::ActorType::kBus, true, false};
  if (s == "motorcycle") return {input::ActorType::kMotorcyclist, true, false};
  if (s == "bicycle") return {input::ActorType::kCyclist, true, false};
  if (s == "pedestrian") return {input::ActorType::kPedestrian, true, false};
  if (s == "train" || s == "unknown") return {input::ActorType::kUnknown, true, false};
  if (s == "parkedVehicle" || s == "constructionZone" || s == "roadBoundary" || s == "building" ||
      s == "pillar" || s == "median_strip") {
    return {input::ActorType::kUnknown, true, true};
  }
  return {};
}

// A state value is <exact>v</exact> or an <intervalStart>/<intervalEnd>
// pair, read as the interval's midpoint. Returns nullptr on success, else
// what is wrong (and, in `bad_text`, the offending text).
const char* ReadValue(const pugi::xml_node& el, double& out, std::string_view& bad_text) {
  if (const pugi::xml_node exact = el.child("exact")) {
    if (ParseNumber(exact.child_value(), out)) return nullptr;
    bad_text = base::TrimWhitespace(exact.child_value());
    return "is not a number";
  }
  const pugi::xml_node lo = el.child("intervalStart");
  const pugi::xml_node hi = el.child("intervalEnd");
  if (!lo || !hi) return "has neither <exact> nor <intervalStart>/<intervalEnd>";
  double a = 0, b = 0;
  if (!ParseNumber(lo.child_value(), a)) {
    bad_text = base::TrimWhitespace(lo.child_value());
    return "intervalStart is not a number";
  }
  if (!ParseNumber(hi.child_value(), b)) {
    bad_text = base::TrimWhitespace(hi.child_value());
    return "intervalEnd is not a number";
  }
  out = 0.5 * (a + b);
  return nullptr;
}

class ScenarioReader {
 public:
  ScenarioReader(std::string_view bytes, std::string_view file_name, std::string_view source)
      : bytes_(bytes), file_(file_name), source_(source) {}

  absl::StatusOr<ReadResult> Run();

 private:
  // "file:LINE"; pugixml's offsets index its copy of the buffer, which equals
  // `bytes_` because no end-of-line conversion is asked for.
  std::string At(const pugi::xml_node& node) const {
    const ptrdiff_t offset = node.offset_debug();
    if (offset < 0) return std::string(file_);
    return absl::StrFormat("%s:%d", file_, mapdb::LineOfOffset(bytes_, static_cast<size_t>(offset)));
  }
  // Counting is cheap, finding a line number is not (a scan from the start):
  // examples are only built while there is room for them.
  template <typename MakeExample>
  void Count(int64_t& counter, MakeExample make) {
    if (report().examples.size() < ReadReport::kMaxExamples) {
      report().Note(counter, make());
    } else {
      ++counter;
    }
  }
  void Remark(std::string text) {
    if (report().examples.size() < ReadReport::kMaxExamples) {
      report().examples.push_back(std::move(text));
    }
  }
  ReadReport& report() { return result_.report; }

  void ReadObstacle(const pugi::xml_node& obstacle);
  void ReadState(const pugi::xml_node& state, std::string_view id, Actor& actor,
                 bool& vector_velocity);
  void CheckTimeBase();
  void ResampleTo10Hz();

  std::string_view bytes_;
  std::string_view file_;
  std::string_view source_;
  ReadResult result_;
  double file_dt_ = kTargetDt;
  int steps_per_file_step_ = 1;  // file_dt_ / kTargetDt.
  std::unordered_set<std::string> ids_;
  // Actors whose velocity came as <velocity>+<velocityY> (a global-frame
  // vector) instead of a speed along the orientation: resampling
  // interpolates their vector, not speed and heading.
  std::unordered_set<std::string> vector_velocity_ids_;
  int static_obstacles_ = 0;
  std::string static_example_;
};

void ScenarioReader::ReadState(const pugi::xml_node& state, std::string_view id, Actor& actor,
                               bool& vector_velocity) {
  ++report().rows;
  // Every value of the state is read before anything is kept, so a
  // malformed state leaves no trace but its count.
  const char* field = "";
  const char* problem = nullptr;
  std::string_view bad_text;
  pugi::xml_node where = state;
  auto fail = [&](const char* f, const char* p, const pugi::xml_node& at, std::string_view text) {
    field = f;
    problem = p;
    where = at;
    bad_text = text;
  };
  double step = 0, x = 0, y = 0;
  const pugi::xml_node time = state.child("time");
  const pugi::xml_node position = state.child("position");
  const pugi::xml_node point = position.child("point");
  const pugi::xml_node xn = point.child("x");
  const pugi::xml_node yn = point.child("y");
  std::string_view text;
  if (!time) {
    fail("", "has no <time>", state, {});
  } else if (const char* p = ReadValue(time, step, text)) {
    fail("time", p, time, text);
  } else if (!position) {
    fail("", "has no <position>", state, {});
  } else if (!point) {
    fail("position", "is not a <point>", position, {});
  } else if (!xn || !yn) {
    fail("position", "lacks <x> or <y>", point, {});
  } else if (!ParseNumber(xn.child_value(), x)) {
    fail("x", "is not a number", xn, base::TrimWhitespace(xn.child_value()));
  } else if (!ParseNumber(yn.child_value(), y)) {
    fail("y", "is not a number", yn, base::TrimWhitespace(yn.child_value()));
  }
  std::optional<double> heading, speed, vy_global;
  for (auto [name, out] : {std::pair{"orientation", &heading}, std::pair{"velocity", &speed},
                           std::pair{"velocityY", &vy_global}}) {
    if (problem != nullptr) break;
    const pugi::xml_node el = state.child(name);
    if (!el) continue;
    double v = 0;
    if (const char* p = ReadValue(el, v, text)) {
      fail(name, p, el, text);
    } else {
      *out = v;
    }
  }
  if (problem != nullptr) {
    Count(report().malformed, [&] {
      std::string example = absl::StrFormat("%s: obstacle %s: state%s%s %s", At(where), id,
                                            *field != '\0' ? " " : "", field, problem);
      if (!bad_text.empty()) example += absl::StrFormat(" ('%s')", bad_text);
      return example + " (state dropped)";
    });
    return;
  }
  ActorState s;
  s.t = step * file_dt_;
  s.x = x;
  s.y = y;
  s.heading = heading;
  if (speed && vy_global) {
    // CommonRoad's point-mass states give the global-frame vector as
    // <velocity> (x) and <velocityY> (y).
    s.vx = *speed;
    s.vy = *vy_global;
    vector_velocity = true;
  } else if (speed && heading) {
    // Everywhere else <velocity> is the signed speed along the orientation.
    s.vx = *speed * std::cos(*heading);
    s.vy = *speed * std::sin(*heading);
  }
  actor.states.push_back(s);
}

void ScenarioReader::ReadObstacle(const pugi::xml_node& obstacle) {
  const std::string_view type_text = base::TrimWhitespace(obstacle.child_value("type"));
  const std::string_view id = base::TrimWhitespace(obstacle.attribute("id").value());
  const TypeInfo type = CommonRoadType(type_text);
  if (type.is_static) {
    ++static_obstacles_;
    if (static_example_.empty()) {
      static_example_ = absl::StrFormat("%s %s (%s)", obstacle.name(), id, type_text);
    }
    return;
  }
  const pugi::xml_node initial = obstacle.child("initialState");
  const pugi::xml_node trajectory = obstacle.child("trajectory");
  auto drop_all = [&](const std::string& why) {
    int64_t states = initial ? 1 : 0;
    for (pugi::xml_node s = trajectory.child("state"); s; s = s.next_sibling("state")) ++states;
    report().rows += states;
    if (states == 0) return;
    report().malformed += states - 1;
    Count(report().malformed, [&] {
      return absl::StrFormat("%s: obstacle '%s': %s (%d states dropped)", At(obstacle), id, why,
                             states);
    });
  };
  if (id.empty()) {
    drop_all("no id attribute");
    return;
  }
  if (!ids_.emplace(id).second) {
    drop_all("duplicate obstacle id");
    return;
  }

  Actor actor;
  actor.id = std::string(id);
  actor.type = type.type;
  if (!type.known) {
    Count(report().unknown_types, [&] {
      return absl::StrFormat("%s: obstacle %s: unknown type '%s' (kept as unknown)",
                             At(obstacle), id, type_text);
    });
  }
  // Only rectangles have a length and width; circles (SinD's pedestrians)
  // and polygons leave the size unset.
  if (const pugi::xml_node rect = obstacle.child("shape").child("rectangle")) {
    for (const auto& size : {std::pair{"length", &actor.length}, std::pair{"width", &actor.width}}) {
      // Plain names, not a structured binding: clang 14 (the fuzz build)
      // cannot capture bindings in the lambda below.
      const char* const name = size.first;
      auto* const field = size.second;
      double v = 0;
      const pugi::xml_node n = rect.child(name);
      if (!n) continue;
      if (!ParseNumber(n.child_value(), v)) {
        Remark(absl::StrFormat("%s: obstacle %s: shape %s '%s' is not a number (size unset)",
                               At(n), id, name, base::TrimWhitespace(n.child_value())));
      } else if (!std::isfinite(v)) {
        Count(report().non_finite, [&] {
          return absl::StrFormat("%s: obstacle %s: non-finite shape %s ignored", At(n), id, name);
        });
      } else {
        *field = v;
      }
    }
  }
  bool vector_velocity = false;
  if (initial) ReadState(initial, id, actor, vector_velocity);
  for (pugi::xml_node s = trajectory.child("state"); s; s = s.next_sibling("state")) {
    ReadState(s, id, actor, vector_velocity);
  }
  if (vector_velocity) vector_velocity_ids_.insert(actor.id);
  result_.scene.actors.push_back(std::move(actor));
}

// Compares how far actors move per step with what their own speeds say. The
// shared highD and SinD files declare 0.1 s but move 2x and ~5x too far for
// it, while their speeds and accelerations agree with each other: the files
// hold every n-th frame of the source under the original header. When the
// implied step is clearly a multiple of 0.1 s, the times are rescaled to it
// (and the track later resampled to 10 Hz like exiD), so a window of 2 s + 3 s
// really spans 5 s of traffic; otherwise the declared time base is kept and
// the disagreement reported. docs/scenes.md records the measured steps.
void ScenarioReader::CheckTimeBase() {
  std::vector<double> implied;
  for (const Actor& a : result_.scene.actors) {
    for (size_t i = 1; i < a.states.size(); ++i) {
      const ActorState& p = a.states[i - 1];
      const ActorState& q = a.states[i];
      if (!p.vx || !q.vx || std::abs(q.t - p.t - file_dt_) > kTimeTolerance) continue;
      const double speed = 0.5 * (std::hypot(*p.vx, *p.vy) + std::hypot(*q.vx, *q.vy));
      if (speed < 2.0) continue;  // Standstill noise says nothing about the clock.
      implied.push_back(std::hypot(q.x - p.x, q.y - p.y) / speed);
    }
  }
  if (implied.size() < 20) return;
  auto mid = implied.begin() + static_cast<ptrdiff_t>(implied.size() / 2);
  std::nth_element(implied.begin(), mid, implied.end());
  const double ratio = *mid / file_dt_;
  if (ratio > 0.8 && ratio < 1.25) return;
  const double multiple = std::round(*mid / kTargetDt);
  const bool clear = multiple >= 1 && std::abs(*mid / kTargetDt - multiple) < 0.15 * multiple;
  if (!clear) {
    Remark(absl::StrFormat(
        "%s: time base: positions move as if each step were %.3f s (median of %d moving steps, "
        "from the file's own speeds), but timeStepSize is %g s; times kept as declared",
        file_, *mid, implied.size(), file_dt_));
    return;
  }
  const double corrected = multiple * kTargetDt;
  Remark(absl::StrFormat(
      "%s: time base corrected: positions move as if each step were %.3f s (median of %d moving "
      "steps, from the file's own speeds), timeStepSize says %g s; steps taken as %.1f s",
      file_, *mid, implied.size(), file_dt_, corrected));
  const double scale = corrected / file_dt_;
  for (Actor& a : result_.scene.actors) {
    for (ActorState& st : a.states) st.t *= scale;
  }
  file_dt_ = corrected;
  steps_per_file_step_ = static_cast<int>(multiple);
  result_.scene.dt = corrected;
  ++report().time_base_corrections;
}

void ScenarioReader::ResampleTo10Hz() {
  const int k = steps_per_file_step_;
  for (Actor& actor : result_.scene.actors) {
    const bool vector_velocity = vector_velocity_ids_.contains(actor.id);
    std::vector<ActorState> out;
    out.reserve(actor.states.size() * static_cast<size_t>(k));
    for (size_t i = 0; i < actor.states.size(); ++i) {
      const ActorState& a = actor.states[i];
      out.push_back(a);
      if (i + 1 == actor.states.size()) break;
      const ActorState& b = actor.states[i + 1];
      // Only between neighbouring file steps: a gap stays a gap (it was
      // counted at the file's rate) and nothing is made outside the track.
      if (std::abs(b.t - a.t - file_dt_) > kTimeTolerance) continue;
      const std::optional<double> turn =
          a.heading && b.heading
              ? std::optional<double>(std::remainder(*b.heading - *a.heading, 2 * std::numbers::pi))
              : std::nullopt;
      for (int j = 1; j < k; ++j) {
        const double f = static_cast<double>(j) / k;
        ActorState m;
        m.t = a.t + f * (b.t - a.t);
        m.x = a.x + f * (b.x - a.x);
        m.y = a.y + f * (b.y - a.y);
        if (turn) m.heading = WrapAngle(*a.heading + f * *turn);
        if (a.vx && b.vx) {
          if (!vector_velocity && m.heading) {
            // Speed-along-heading states: interpolate the file's signed speed
            // (recovered exactly by projecting onto the heading) and point it
            // along the interpolated heading.
            const double sa = *a.vx * std::cos(*a.heading) + *a.vy * std::sin(*a.heading);
            const double sb = *b.vx * std::cos(*b.heading) + *b.vy * std::sin(*b.heading);
            const double speed = sa + f * (sb - sa);
            m.vx = speed * std::cos(*m.heading);
            m.vy = speed * std::sin(*m.heading);
          } else {
            m.vx = *a.vx + f * (*b.vx - *a.vx);
            m.vy = *a.vy + f * (*b.vy - *a.vy);
          }
        }
        out.push_back(m);
        ++report().resampled_states;
      }
    }
    actor.states = std::move(out);
  }
  result_.scene.dt = kTargetDt;
}

absl::StatusOr<ReadResult> ScenarioReader::Run() {
  if (base::TrimWhitespace(bytes_).empty()) {
    return absl::InvalidArgumentError(absl::StrFormat("%s: the file is empty", file_));
  }
  pugi::xml_document doc;
  // No parse_eol (node offsets stay file offsets, for line numbers) and no
  // whitespace PCDATA: the indentation of ~550 MB of states is never stored.
  constexpr unsigned kParseOptions = pugi::parse_cdata | pugi::parse_escapes;
  const pugi::xml_parse_result parsed =
      doc.load_buffer(bytes_.data(), bytes_.size(), kParseOptions, pugi::encoding_utf8);
  if (!parsed) {
    const size_t offset = static_cast<size_t>(std::max<ptrdiff_t>(0, parsed.offset));
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s:%d: XML parse error: %s (truncated or not XML?)", file_,
        mapdb::LineOfOffset(bytes_, offset), parsed.description()));
  }
  const pugi::xml_node root = doc.document_element();
  if (!Is(root, "commonRoad")) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: root element is <%s>, expected <commonRoad> (not a CommonRoad scenario)",
        root ? At(root) : std::string(file_), root.name()));
  }
  const std::string_view dt_text = base::TrimWhitespace(root.attribute("timeStepSize").value());
  if (dt_text.empty()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: <commonRoad> has no timeStepSize attribute", At(root)));
  }
  if (!ParseNumber(dt_text, file_dt_) || !std::isfinite(file_dt_) || file_dt_ <= 0.0) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: timeStepSize '%s' is not a positive number", At(root), dt_text));
  }
  const double steps = file_dt_ / kTargetDt;
  const double rounded = std::round(steps);
  if (rounded < 1.0 || rounded > 1000.0 || std::abs(steps - rounded) > 1e-6) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "%s: timeStepSize %s s is not a multiple of %g s, so the scenario cannot be put on the "
        "10 Hz time base",
        At(root), dt_text, kTargetDt));
  }
  steps_per_file_step_ = static_cast<int>(rounded);

  Scene& scene = result_.scene;
  scene.source = std::string(source_);
  scene.recording_id = mapdb::FileStem(file_);
  scene.map_id = scene.recording_id;  // Each scenario file is its own map in the store.
  scene.dt = file_dt_;

  for (pugi::xml_node n = root.first_child(); n; n = n.next_sibling()) {
    if (n.type() != pugi::node_element) continue;
    if (Is(n, "dynamicObstacle")) {
      ReadObstacle(n);
    } else if (Is(n, "obstacle")) {  // 2018b: the role says what it is.
      const std::string_view role = base::TrimWhitespace(n.child_value("role"));
      const bool dynamic = role == "dynamic" || (role != "static" && n.child("trajectory"));
      if (dynamic) {
        ReadObstacle(n);
      } else {
        ++static_obstacles_;
        if (static_example_.empty()) {
          static_example_ = absl::StrFormat("obstacle %s (role %s, %s)",
                                            base::TrimWhitespace(n.attribute("id").value()),
                                            role.empty() ? "none" : role,
                                            base::TrimWhitespace(n.child_value("type")));
        }
      }
    } else if (Is(n, "staticObstacle") || Is(n, "environmentObstacle") ||
               Is(n, "phantomObstacle")) {
      ++static_obstacles_;
      if (static_example_.empty()) {
        static_example_ = absl::StrFormat("%s %s (%s)", n.name(), base::TrimWhitespace(n.attribute("id").value()),
                                          base::TrimWhitespace(n.child_value("type")));
      }
    }
  }
  if (static_obstacles_ > 0) {
    Remark(absl::StrFormat("%s: %d static obstacle(s) skipped (not actors), e.g. %s", file_,
                           static_obstacles_, static_example_));
  }

  // Bad rows are counted at the file's own rate (a gap is a missing file
  // step), then the clean tracks are filled in to 10 Hz.
  NormaliseScene(scene, report(), file_);
  CheckTimeBase();
  if (steps_per_file_step_ > 1) ResampleTo10Hz();
  return std::move(result_);
}

}  // namespace

absl::StatusOr<ReadResult> ReadCommonRoadScenario(std::string_view bytes,
                                                  std::string_view file_name,
                                                  std::string_view source) {
  // pugixml reports parse errors by value; only an allocation failure could
  // throw, and readers never throw.
  try {
    ScenarioReader reader(bytes, file_name, source);
    return reader.Run();
  } catch (const std::exception& e) {
    return absl::InternalError(
        absl::StrFormat("%s: CommonRoad read failed: %s", file_name, e.what()));
  }
}

}  // namespace lanercnn::scenes
