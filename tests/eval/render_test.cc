// Tests of the window pictures: a hand-made straight road with one target and
// one other actor checks the SVG's structure (well-formed, one polyline per
// mode, opacities ordered by probability, y flipped, text escaped,
// byte-identical reruns); the demo intersection gives the README picture.
// When rsvg-convert is installed the pictures are also rasterised to PNG, so a
// person can look at them; the test never depends on it.
#include "render.h"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <initializer_list>
#include <fstream>
#include <iostream>
#include <limits>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include <pugixml.hpp>

#include "gtest/gtest.h"
#include "lanercnn/mapdb/importer.h"
#include "lanercnn/mapdb/segmentation.h"
#include "test_support.h"

namespace lanercnn::eval {
namespace {

using mapdb::Point2;
using mapdb::Polyline;

// ---- The hand-made scene -------------------------------------------------------

Polyline Line(double x0, double x1, double y) {
  Polyline out;
  const int n = static_cast<int>(std::round(std::abs(x1 - x0) / 10.0));
  for (int i = 0; i <= n; ++i) out.push_back({x0 + (x1 - x0) * i / n, y});
  return out;
}

mapdb::Lane StraightLane(double x0, double x1, double y, bool intersection = false) {
  mapdb::Lane lane;
  lane.source_id = "lane";
  lane.centerline = Line(x0, x1, y);
  // Driving east the left bound is to the north; driving west, to the south.
  const double side = x1 > x0 ? 1.75 : -1.75;
  lane.left_boundary = Line(x0, x1, y + side);
  lane.right_boundary = Line(x0, x1, y - side);
  lane.attributes.is_intersection = intersection;
  return lane;
}

// Two eastbound lanes (y = 0 and y = -3.5), one westbound (y = 3.5); the
// y = 0 lane is split at x = 20..40 by an intersection lane; one lane far away.
mapdb::LaneGraph StraightRoad() {
  mapdb::LaneGraph g;
  g.lanes.push_back(StraightLane(-80, 20, 0));
  g.lanes.push_back(StraightLane(20, 40, 0, /*intersection=*/true));
  g.lanes.push_back(StraightLane(40, 100, 0));
  g.lanes.push_back(StraightLane(-80, 100, -3.5));
  g.lanes.push_back(StraightLane(100, -80, 3.5));
  g.lanes.push_back(StraightLane(1000, 1100, 0));  // Outside any view here.
  g.relations.push_back({0, 1, mapdb::LaneRelationType::kSuccessor});
  g.relations.push_back({1, 2, mapdb::LaneRelationType::kSuccessor});
  return g;
}

double Smooth(double u) { return u * u * (3 - 2 * u); }

constexpr int kPast = 20;
constexpr int kFuture = 30;

input::GridState At(double x, double y) {
  input::GridState s;
  s.valid = true;
  s.x = x;
  s.y = y;
  return s;
}

// Target "car<&>7": 8 m/s east along y = 0, present at the origin, then a lane
// change to y = -3.5. Context actor: westbound on y = 3.5, 9 m/s, no heading
// and no size (so both fall back to the displacement and 4.5 x 1.8 m).
input::Window StraightRoadWindow() {
  input::Window w;
  w.id = "rec<1>&x@20";
  w.source = "hand-made";
  w.recording_id = "rec<1>&x";
  w.map_id = "straight_road";
  w.present_frame = 20;
  w.present_time = 2.0;
  w.past_steps = kPast;
  w.future_steps = kFuture;
  w.dt = 0.1;

  input::WindowTrack target;
  target.id = "car<&>7";
  target.type = input::ActorType::kVehicle;
  target.length = 4.6;
  target.width = 1.9;
  for (int i = 0; i < kPast; ++i) target.steps.push_back(At(-15.2 + 0.8 * i, 0.0));
  target.steps.back().heading = 0.0;
  for (int i = 1; i <= kFuture; ++i) {
    target.steps.push_back(At(0.8 * i, -3.5 * Smooth(i / 30.0)));
  }
  input::WindowTrack other;
  other.id = "ctx-1";
  other.type = input::ActorType::kVehicle;
  for (int i = 0; i < kPast + kFuture; ++i) {
    other.steps.push_back(At(10.0 - 0.9 * (i - (kPast - 1)), 3.5));
  }
  w.tracks = {target, other};
  w.target_indices = {0};
  return w;
}

std::vector<MultiModalPrediction> TwoModes() {
  MultiModalPrediction p;
  Trajectory change, keep;
  for (int i = 1; i <= kFuture; ++i) {
    change.push_back({0.82 * i, -3.3 * Smooth(i / 30.0)});
    keep.push_back({0.78 * i, 0.0});
  }
  p.modes = {change, keep};
  p.probabilities = {0.7, 0.3};
  return {p};
}

// ---- SVG reading helpers -------------------------------------------------------

struct Parsed {
  pugi::xml_document doc;
  bool ok = false;
};

void Parse(const std::string& svg, Parsed* out) {
  const pugi::xml_parse_result r = out->doc.load_buffer(svg.data(), svg.size());
  out->ok = static_cast<bool>(r);
  EXPECT_TRUE(out->ok) << r.description() << " at offset " << r.offset;
}

bool HasClass(const pugi::xml_node& n, const std::string& cls) {
  std::istringstream in(n.attribute("class").value());
  std::string word;
  while (in >> word) {
    if (word == cls) return true;
  }
  return false;
}

std::vector<pugi::xml_node> ByClass(const pugi::xml_document& doc, const std::string& element,
                                    const std::string& cls) {
  std::vector<pugi::xml_node> out;
  struct Walker : pugi::xml_tree_walker {
    const std::string* element;
    const std::string* cls;
    std::vector<pugi::xml_node>* out;
    bool for_each(pugi::xml_node& n) override {
      if (n.type() == pugi::node_element && element->compare(n.name()) == 0 && HasClass(n, *cls)) {
        out->push_back(n);
      }
      return true;
    }
  } walker;
  walker.element = &element;
  walker.cls = &cls;
  walker.out = &out;
  const_cast<pugi::xml_document&>(doc).traverse(walker);
  return out;
}

std::vector<Point2> PointsOf(const pugi::xml_node& polyline) {
  std::string s = polyline.attribute("points").value();
  for (char& c : s) {
    if (c == ',') c = ' ';
  }
  std::istringstream in(s);
  std::vector<Point2> out;
  Point2 p;
  while (in >> p.x >> p.y) out.push_back(p);
  return out;
}

void WriteFile(const std::filesystem::path& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  f << text;
  ASSERT_TRUE(f.good()) << path;
}

// Rasterises `svg` next to it when rsvg-convert exists; returns the PNG path
// or empty. A renderer that rejects the file is a failure: it means the SVG
// is not what browsers will accept either.
std::filesystem::path MaybePng(const std::filesystem::path& svg) {
  if (std::system("command -v rsvg-convert >/dev/null 2>&1") != 0) return {};
  std::filesystem::path png = svg;
  png.replace_extension(".png");
  const std::string cmd = "rsvg-convert -b white -o '" + png.string() + "' '" + svg.string() + "'";
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
  EXPECT_TRUE(std::filesystem::exists(png) && std::filesystem::file_size(png) > 1000) << png;
  std::cout << "picture: " << png << "\n";
  return png;
}

std::string Render(const input::Window& w, const mapdb::LaneGraph* lanes,
                   const std::vector<MultiModalPrediction>& preds, RenderOptions options = {}) {
  return RenderWindowSvg(w, nullptr, lanes, preds, options);
}

// ---- Structure -----------------------------------------------------------------

TEST(RenderTest, IsStandaloneSvgWithViewBox) {
  const mapdb::LaneGraph road = StraightRoad();
  const std::string svg = Render(StraightRoadWindow(), &road, TwoModes());
  Parsed p;
  Parse(svg, &p);
  ASSERT_TRUE(p.ok);
  const pugi::xml_node root = p.doc.document_element();
  EXPECT_STREQ(root.name(), "svg");
  EXPECT_STREQ(root.attribute("xmlns").value(), "http://www.w3.org/2000/svg");
  EXPECT_STREQ(root.attribute("version").value(), "1.1");
  const std::string view_box = root.attribute("viewBox").value();
  EXPECT_EQ(view_box.rfind("0 0 900.00 ", 0), 0u) << view_box;
  // No external resources: the only reference is the internal clip path.
  EXPECT_EQ(svg.find("href"), std::string::npos);
  EXPECT_EQ(svg.find("<script"), std::string::npos);
  EXPECT_EQ(svg.find("<image"), std::string::npos);
  EXPECT_FALSE(ByClass(p.doc, "g", "legend").empty());
  EXPECT_FALSE(ByClass(p.doc, "g", "scale-bar").empty());
  EXPECT_NE(svg.find(">10 m</text>"), std::string::npos) << "scale bar of 10 m at ~13 px/m";
}

TEST(RenderTest, OnePolylinePerModeWithOpacityOrderedByProbability) {
  const mapdb::LaneGraph road = StraightRoad();
  Parsed p;
  Parse(Render(StraightRoadWindow(), &road, TwoModes()), &p);
  ASSERT_TRUE(p.ok);
  const auto modes = ByClass(p.doc, "polyline", "mode");
  ASSERT_EQ(modes.size(), 2u);
  double best = -1, second = -1;
  for (const auto& m : modes) {
    const std::string title = m.child("title").text().get();
    const double opacity = m.attribute("stroke-opacity").as_double();
    EXPECT_EQ(PointsOf(m).size(), 31u) << "present + 30 future steps";
    if (title.find("mode 1,") != std::string::npos) {
      best = opacity;
      EXPECT_NE(title.find("p = 0.70"), std::string::npos) << title;
    } else {
      second = opacity;
      EXPECT_NE(title.find("p = 0.30"), std::string::npos) << title;
    }
  }
  EXPECT_DOUBLE_EQ(best, 1.0);
  EXPECT_NEAR(second, 0.15 + 0.85 * 0.3 / 0.7, 0.006);
  EXPECT_GT(best, second);
  // The less likely mode is drawn first, so the best one lies on top.
  EXPECT_LT(modes[0].attribute("stroke-opacity").as_double(),
            modes[1].attribute("stroke-opacity").as_double());
  EXPECT_EQ(ByClass(p.doc, "circle", "mode-end").size(), 2u);
  std::vector<std::string> labels;
  for (const auto& l : ByClass(p.doc, "text", "mode-label")) labels.push_back(l.text().get());
  EXPECT_EQ(labels, (std::vector<std::string>{"70%", "30%"}));  // Placed best first.
}

TEST(RenderTest, DrawsPastGroundTruthActorsAndLanes) {
  const mapdb::LaneGraph road = StraightRoad();
  Parsed p;
  Parse(Render(StraightRoadWindow(), &road, TwoModes()), &p);
  ASSERT_TRUE(p.ok);
  const auto past = ByClass(p.doc, "polyline", "target-past");
  ASSERT_EQ(past.size(), 1u);
  EXPECT_EQ(PointsOf(past[0]).size(), 20u);
  EXPECT_EQ(ByClass(p.doc, "circle", "target-past-dot").size(), 20u);
  const auto gt = ByClass(p.doc, "polyline", "ground-truth");
  ASSERT_EQ(gt.size(), 1u);
  EXPECT_EQ(PointsOf(gt[0]).size(), 31u);
  EXPECT_FALSE(std::string(gt[0].attribute("stroke-dasharray").value()).empty());
  // The ground truth starts where the history ends.
  EXPECT_EQ(PointsOf(gt[0]).front().x, PointsOf(past[0]).back().x);
  EXPECT_EQ(ByClass(p.doc, "polygon", "target-box").size(), 1u);
  const auto ctx = ByClass(p.doc, "polygon", "context-box");
  ASSERT_EQ(ctx.size(), 1u);
  EXPECT_EQ(ByClass(p.doc, "polyline", "context-tail").size(), 1u);
  EXPECT_EQ(PointsOf(ByClass(p.doc, "polyline", "context-tail")[0]).size(), 11u);

  // Five lanes reach into the view; the far one is clipped away entirely.
  EXPECT_EQ(ByClass(p.doc, "polyline", "lane-centre").size(), 5u);
  EXPECT_EQ(ByClass(p.doc, "polygon", "lane-surface").size(), 5u);
  EXPECT_EQ(ByClass(p.doc, "polyline", "lane-boundary").size(), 10u);
  EXPECT_EQ(ByClass(p.doc, "polygon", "intersection").size(), 1u);
  EXPECT_FALSE(ByClass(p.doc, "polyline", "lane-arrow").empty());

  // Boundaries can be switched off, and so can the other actors.
  RenderOptions bare;
  bare.show_lane_boundaries = false;
  bare.show_context_actors = false;
  Parsed q;
  Parse(Render(StraightRoadWindow(), &road, TwoModes(), bare), &q);
  ASSERT_TRUE(q.ok);
  EXPECT_TRUE(ByClass(q.doc, "polyline", "lane-boundary").empty());
  EXPECT_TRUE(ByClass(q.doc, "polygon", "context-box").empty());
  EXPECT_EQ(ByClass(q.doc, "polyline", "lane-centre").size(), 5u);
}

TEST(RenderTest, ClipsLaneGeometryToTheView) {
  const mapdb::LaneGraph road = StraightRoad();
  const input::Window w = StraightRoadWindow();
  const auto preds = TwoModes();
  const RenderView view = ComputeRenderView(w, preds, {});
  Parsed p;
  Parse(Render(w, &road, preds), &p);
  ASSERT_TRUE(p.ok);
  // Lanes run from x = -80 to 100 m; only the view (plus a few metres of
  // slack, trimmed by the clip path) is written.
  const double slack_px = 4.0 * view.scale_px_per_m + 0.01;
  for (const auto& l : ByClass(p.doc, "polyline", "lane-centre")) {
    for (const Point2& q : PointsOf(l)) {
      EXPECT_GE(q.x, -slack_px);
      EXPECT_LE(q.x, view.width_px + slack_px);
    }
  }
}

TEST(RenderTest, MapsWorldToPixelsWithYFlipped) {
  const input::Window w = StraightRoadWindow();
  const auto preds = TwoModes();
  const RenderView view = ComputeRenderView(w, preds, {});
  // Fitted box by hand: x in [-15.2, 24.6] (past start, mode 1's end),
  // y in [-3.5, 0]; plus 15 m: x [-30.2, 39.6] (69.8 m), y [-18.5, 15]
  // (33.5 m), then heightened to half the width about y = -1.75.
  EXPECT_NEAR(view.world.min_x, -30.2, 1e-9);
  EXPECT_NEAR(view.world.max_x, 39.6, 1e-9);
  EXPECT_NEAR(view.world.min_y, -19.2, 1e-9);
  EXPECT_NEAR(view.world.max_y, 15.7, 1e-9);
  const double scale = 900.0 / 69.8;
  EXPECT_NEAR(view.scale_px_per_m, scale, 1e-9);
  EXPECT_NEAR(view.map_height_px, 34.9 * scale, 1e-9);

  const mapdb::LaneGraph road = StraightRoad();
  Parsed p;
  Parse(Render(w, &road, preds), &p);
  ASSERT_TRUE(p.ok);
  const auto past = PointsOf(ByClass(p.doc, "polyline", "target-past").at(0));
  // The first past point (-15.2, 0): 15 m right of the left edge and 15.7 m
  // below the top edge.
  EXPECT_NEAR(past.front().x, 15.0 * scale, 0.006);
  EXPECT_NEAR(past.front().y, view.map_top_px + 15.7 * scale, 0.006);
  // North is up: the ground truth ends 3.5 m south of the present, i.e. lower
  // in the picture.
  const auto gt = PointsOf(ByClass(p.doc, "polyline", "ground-truth").at(0));
  EXPECT_NEAR(gt.back().y - gt.front().y, 3.5 * scale, 0.011);
  EXPECT_NEAR(gt.back().x - gt.front().x, 24.0 * scale, 0.011);
  // The context actor (westbound, y = 3.5) is above the target in the picture.
  const auto ctx = PointsOf(ByClass(p.doc, "polygon", "context-box").at(0));
  ASSERT_EQ(ctx.size(), 4u);
  EXPECT_LT(ctx[0].y, past.back().y);
  // The target's box: 4.6 m long along x, 1.9 m wide.
  const auto box = PointsOf(ByClass(p.doc, "polygon", "target-box").at(0));
  ASSERT_EQ(box.size(), 4u);
  EXPECT_NEAR(std::abs(box[0].x - box[1].x), 4.6 * scale, 0.011);
  EXPECT_NEAR(std::abs(box[1].y - box[2].y), 1.9 * scale, 0.011);
}

TEST(RenderTest, ViewRadiusCentresOnTheFirstTarget) {
  RenderOptions o;
  o.view_radius_m = 30;
  const RenderView view = ComputeRenderView(StraightRoadWindow(), TwoModes(), o);
  EXPECT_DOUBLE_EQ(view.world.min_x, -30);
  EXPECT_DOUBLE_EQ(view.world.max_x, 30);
  EXPECT_DOUBLE_EQ(view.world.min_y, -30);
  EXPECT_DOUBLE_EQ(view.world.max_y, 30);
  EXPECT_DOUBLE_EQ(view.scale_px_per_m, 15.0);
}

TEST(RenderTest, EscapesIdsAndTitle) {
  const mapdb::LaneGraph road = StraightRoad();
  RenderOptions o;
  o.title = "minADE6 <1 m & \"good\"";
  const std::string svg = Render(StraightRoadWindow(), &road, TwoModes(), o);
  EXPECT_EQ(svg.find("car<&>7"), std::string::npos);
  EXPECT_EQ(svg.find("rec<1>"), std::string::npos);
  EXPECT_NE(svg.find("car&lt;&amp;&gt;7"), std::string::npos);
  EXPECT_NE(svg.find("rec&lt;1&gt;&amp;x@20"), std::string::npos);
  Parsed p;
  Parse(svg, &p);
  ASSERT_TRUE(p.ok);
  const auto labels = ByClass(p.doc, "text", "target-label");
  ASSERT_EQ(labels.size(), 1u);
  EXPECT_STREQ(labels[0].text().get(), "car<&>7");
  const auto title = ByClass(p.doc, "g", "title");
  ASSERT_EQ(title.size(), 1u);
  EXPECT_STREQ(title[0].first_child().text().get(), "minADE6 <1 m & \"good\"");
  EXPECT_NE(std::string(title[0].last_child().text().get()).find("rec<1>&x@20"),
            std::string::npos);
}

TEST(RenderTest, IsDeterministic) {
  const mapdb::LaneGraph road = StraightRoad();
  const std::string a = Render(StraightRoadWindow(), &road, TwoModes());
  const mapdb::LaneGraph road2 = StraightRoad();
  const std::string b = Render(StraightRoadWindow(), &road2, TwoModes());
  EXPECT_EQ(a, b);
  EXPECT_EQ(a, Render(StraightRoadWindow(), &road, TwoModes()));
}

TEST(RenderTest, RendersWithoutPredictionsOrLanes) {
  const mapdb::LaneGraph road = StraightRoad();
  for (const mapdb::LaneGraph* lanes : {&road, static_cast<const mapdb::LaneGraph*>(nullptr)}) {
    Parsed p;
    Parse(Render(StraightRoadWindow(), lanes, {}), &p);
    ASSERT_TRUE(p.ok);
    EXPECT_TRUE(ByClass(p.doc, "polyline", "mode").empty());
    EXPECT_EQ(ByClass(p.doc, "polyline", "target-past").size(), 1u);
    EXPECT_EQ(ByClass(p.doc, "polyline", "ground-truth").size(), 1u);
    EXPECT_EQ(ByClass(p.doc, "polyline", "lane-centre").empty(), lanes == nullptr);
  }
  // The view then fits the past and the ground truth alone.
  const RenderView view = ComputeRenderView(StraightRoadWindow(), {}, {});
  EXPECT_NEAR(view.world.max_x, 24.0 + 15.0, 1e-9);
}

TEST(RenderTest, DrawsRegionGraphLanesWhenNoLaneGraphIsGiven) {
  const mapdb::LaneGraph road = StraightRoad();
  const mapdb::SegmentedLaneGraph segmented = mapdb::SegmentLaneGraph(road);
  mapdb::RegionData data;
  data.map_id = "straight_road";
  for (size_t i = 0; i < road.lanes.size(); ++i) {
    mapdb::RegionLane lane;
    lane.map_index = static_cast<int32_t>(i);
    lane.source_id = road.lanes[i].source_id;
    lane.attributes = road.lanes[i].attributes;
    data.lanes.push_back(lane);
  }
  for (size_t i = 0; i < segmented.segments.size(); ++i) {
    const mapdb::Segment& s = segmented.segments[i];
    // Leave out a stretch of lane 3 to check that a gap splits the line.
    if (s.lane == 3 && s.index_in_lane >= 75 && s.index_in_lane < 80) continue;
    mapdb::RegionSegment r;
    r.map_index = static_cast<int32_t>(i);
    r.lane = s.lane;
    r.index_in_lane = s.index_in_lane;
    r.start = s.start;
    r.end = s.end;
    r.center = s.center();
    data.segments.push_back(r);
    data.lanes[static_cast<size_t>(s.lane)].map_segment_count++;
    data.segment_left.push_back(-1);
    data.segment_right.push_back(-1);
  }
  const mapdb::RegionGraph region(std::move(data));
  Parsed p;
  Parse(RenderWindowSvg(StraightRoadWindow(), &region, nullptr, TwoModes(), {}), &p);
  ASSERT_TRUE(p.ok);
  EXPECT_EQ(ByClass(p.doc, "polyline", "lane-centre").size(), 6u);  // Lane 3 in two pieces.
  EXPECT_EQ(ByClass(p.doc, "polyline", "lane-surface").size(), 6u);  // Strokes, no bounds.
  EXPECT_TRUE(ByClass(p.doc, "polyline", "lane-boundary").empty());

  // Given both, the LaneGraph (with its boundaries) is drawn.
  Parsed both;
  Parse(RenderWindowSvg(StraightRoadWindow(), &region, &road, TwoModes(), {}), &both);
  ASSERT_TRUE(both.ok);
  EXPECT_EQ(ByClass(both.doc, "polyline", "lane-boundary").size(), 10u);
}

TEST(RenderTest, SurvivesHostileInput) {
  input::Window w = StraightRoadWindow();
  w.id = std::string("bad\x01utf8\xC3(\xFF") + "\xEF\xBF\xBF";
  w.tracks[0].id = "\"quoted\" & 'single'";
  w.target_indices = {0, 7};  // 7 is out of range.
  auto preds = TwoModes();
  preds[0].modes[1][5] = {std::numeric_limits<double>::quiet_NaN(), 0};
  preds[0].probabilities = {0.7};  // One short.
  preds.push_back(preds[0]);
  RenderOptions o;
  o.width_px = std::numeric_limits<double>::infinity();
  o.margin_m = -3;
  const mapdb::LaneGraph road = StraightRoad();
  const std::string svg = Render(w, &road, preds, o);
  Parsed p;
  Parse(svg, &p);
  ASSERT_TRUE(p.ok);
  EXPECT_EQ(ByClass(p.doc, "polyline", "mode").size(), 2u);
  EXPECT_EQ(svg.find("nan"), std::string::npos);
  EXPECT_EQ(svg.find("inf"), std::string::npos);
  EXPECT_EQ(svg.find('\x01'), std::string::npos);

  // A wild point far outside a fixed view stays a short number.
  auto far = TwoModes();
  far[0].modes[0][10] = {1e300, -1e300};
  RenderOptions radius;
  radius.view_radius_m = 30;
  const std::string far_svg = Render(StraightRoadWindow(), &road, far, radius);
  EXPECT_LT(far_svg.size(), 100000u);
  Parsed f;
  Parse(far_svg, &f);
  EXPECT_TRUE(f.ok);

  input::Window empty;
  Parsed q;
  Parse(RenderWindowSvg(empty, nullptr, nullptr, {}, {}), &q);
  EXPECT_TRUE(q.ok);
}

// ---- Pictures ------------------------------------------------------------------

// A lane-following path: centrelines end to end, sampled by arc length.
class Path {
 public:
  Path(std::initializer_list<const mapdb::Lane*> lanes) {
    for (const mapdb::Lane* lane : lanes) {
      for (const Point2& q : lane->centerline) {
        if (pts_.empty() || std::hypot(q.x - pts_.back().x, q.y - pts_.back().y) > 1e-6) {
          pts_.push_back(q);
        }
      }
    }
  }
  // Position at arc length `s`, shifted `lateral` metres to the left;
  // extrapolated straight beyond the end.
  Point2 At(double s, double lateral = 0) const {
    s = std::max(s, 0.0);
    for (size_t i = 1; i < pts_.size(); ++i) {
      const double len = std::hypot(pts_[i].x - pts_[i - 1].x, pts_[i].y - pts_[i - 1].y);
      if (s <= len || i + 1 == pts_.size()) {
        const double ux = (pts_[i].x - pts_[i - 1].x) / len, uy = (pts_[i].y - pts_[i - 1].y) / len;
        return {pts_[i - 1].x + ux * s - uy * lateral, pts_[i - 1].y + uy * s + ux * lateral};
      }
      s -= len;
    }
    return pts_.back();
  }
  double HeadingAt(double s) const {
    const Point2 a = At(s), b = At(s + 0.5);
    return std::atan2(b.y - a.y, b.x - a.x);
  }

 private:
  Polyline pts_;
};

// The lane that runs from near `a` to near `b`.
const mapdb::Lane* LaneBetween(const mapdb::LaneGraph& g, Point2 a, Point2 b) {
  const mapdb::Lane* best = nullptr;
  double best_d = 1e18;
  for (const mapdb::Lane& lane : g.lanes) {
    const Point2 f = lane.centerline.front(), l = lane.centerline.back();
    const double d = std::hypot(f.x - a.x, f.y - a.y) + std::hypot(l.x - b.x, l.y - b.y);
    if (d < best_d) {
      best_d = d;
      best = &lane;
    }
  }
  EXPECT_LT(best_d, 4.0) << "no lane from (" << a.x << ", " << a.y << ") to (" << b.x << ", "
                         << b.y << ")";
  return best;
}

// s(t) = s0 + v t + a t^2 / 2, never reversing.
double Travel(double s0, double v, double a, double t) {
  if (a < 0 && t > -v / a) t = -v / a;
  return s0 + v * t + 0.5 * a * t * t;
}

input::WindowTrack Follow(const std::string& id, const Path& path, double s0, double v, double a,
                           std::optional<double> length = std::nullopt) {
  input::WindowTrack t;
  t.id = id;
  t.type = input::ActorType::kVehicle;
  t.length = length;
  for (int i = 0; i < kPast + kFuture; ++i) {
    const double time = (i - (kPast - 1)) * 0.1;
    const Point2 p = path.At(Travel(s0, v, a, time));
    t.steps.push_back(At(p.x, p.y));
  }
  return t;
}

Trajectory Mode(const Path& path, double s0, double v, double a, double drift) {
  Trajectory m;
  for (int i = 1; i <= kFuture; ++i) {
    const double time = i * 0.1;
    m.push_back(path.At(Travel(s0, v, a, time), drift * time * time));
  }
  return m;
}

TEST(RenderTest, WritesPictures) {
  const auto dir = testing::MakeTempDir("render");
  const mapdb::LaneGraph road = StraightRoad();
  RenderOptions o;
  o.title = "Straight road: lane change, 2 modes";
  WriteFile(dir / "straight_road.svg", Render(StraightRoadWindow(), &road, TwoModes(), o));
  WriteFile(dir / "straight_road_no_predictions.svg", Render(StraightRoadWindow(), &road, {}));
  MaybePng(dir / "straight_road.svg");

  // The demo intersection (data/demo_intersection.osm, our own map): a car
  // from the west arm turning left, an oncoming car going straight, a car
  // waiting on the south arm and a pedestrian. Trajectories are synthetic.
  const std::string osm = testing::ReadTextFile(testing::SourcePath("data/demo_intersection.osm"));
  auto graph = mapdb::ImportMap(osm, "demo_intersection.osm", mapdb::MapFormat::kUnspecified, {});
  ASSERT_TRUE(graph.ok()) << graph.status();
  double min_x = 1e18, max_x = -1e18, min_y = 1e18, max_y = -1e18;
  for (const auto& lane : graph->lanes) {
    for (const Point2& q : lane.centerline) {
      min_x = std::min(min_x, q.x);
      max_x = std::max(max_x, q.x);
      min_y = std::min(min_y, q.y);
      max_y = std::max(max_y, q.y);
    }
  }
  const Point2 c{(min_x + max_x) / 2, (min_y + max_y) / 2};  // The map is symmetric.
  auto P = [&](double x, double y) { return Point2{c.x + x, c.y + y}; };
  auto L = [&](Point2 a, Point2 b) { return LaneBetween(*graph, a, b); };
  const mapdb::Lane* west_in = L(P(-70, -1.75), P(-10, -1.75));
  const mapdb::Lane* east_in = L(P(70, 1.75), P(10, 1.75));
  const mapdb::Lane* south_in = L(P(1.75, -70), P(1.75, -10));
  const mapdb::Lane* north_out = L(P(1.75, 10), P(1.75, 70));
  const mapdb::Lane* south_out = L(P(-1.75, -10), P(-1.75, -70));
  const mapdb::Lane* east_out = L(P(10, -1.75), P(70, -1.75));
  const mapdb::Lane* west_out = L(P(-10, 1.75), P(-70, 1.75));
  const Path west_left{west_in, L(P(-10, -1.75), P(1.75, 10)), north_out};
  const Path west_straight{west_in, L(P(-10, -1.75), P(10, -1.75)), east_out};
  const Path west_right{west_in, L(P(-10, -1.75), P(-1.75, -10)), south_out};
  const Path east_straight{east_in, L(P(10, 1.75), P(-10, 1.75)), west_out};
  const Path east_left{east_in, L(P(10, 1.75), P(-1.75, -10)), south_out};
  const Path south_approach{south_in};

  input::Window w;
  w.id = "demo@12.0";
  w.source = "synthetic";
  w.recording_id = "demo";
  w.map_id = "demo_intersection";
  w.present_frame = 120;
  w.present_time = 12.0;
  w.past_steps = kPast;
  w.future_steps = kFuture;
  w.tracks.push_back(Follow("car-12", west_left, 57, 7.5, -0.5, 4.7));
  w.tracks.push_back(Follow("car-31", east_straight, 44, 8.5, 0.0));
  input::WindowTrack waiting;
  waiting.id = "car-40";
  waiting.type = input::ActorType::kVehicle;
  waiting.length = 4.9;
  waiting.width = 2.0;
  for (int i = 0; i < kPast + kFuture; ++i) {
    const Point2 q = south_approach.At(54.5);  // 5.5 m before the stop line.
    waiting.steps.push_back(At(q.x, q.y));
    waiting.steps.back().heading = south_approach.HeadingAt(54.5);
  }
  input::WindowTrack walker;
  walker.id = "ped-3";
  walker.type = input::ActorType::kPedestrian;
  for (int i = 0; i < kPast + kFuture; ++i) walker.steps.push_back(At(c.x - 13.5, c.y + 6 + 0.13 * i));
  w.tracks.push_back(waiting);
  w.tracks.push_back(walker);
  w.target_indices = {0, 1};

  MultiModalPrediction left;
  left.modes = {Mode(west_left, 57, 7.5, -0.7, 0.05), Mode(west_left, 57, 7.5, -1.6, -0.1),
                Mode(west_straight, 57, 7.5, 0.2, 0.0), Mode(west_left, 57, 7.5, 0.4, 0.15),
                Mode(west_right, 57, 7.5, -1.2, 0.0), Mode(west_straight, 57, 7.5, -2.6, 0.0)};
  left.probabilities = {0.41, 0.22, 0.15, 0.1, 0.07, 0.05};
  MultiModalPrediction oncoming;
  oncoming.modes = {Mode(east_straight, 44, 8.5, 0.0, 0.0), Mode(east_left, 44, 8.5, -1.5, 0.0),
                    Mode(east_straight, 44, 8.5, -2.8, 0.0)};
  oncoming.probabilities = {0.78, 0.14, 0.08};

  RenderOptions demo;
  demo.title = "Demo intersection: left turn and oncoming car (synthetic trajectories)";
  const std::string svg = RenderWindowSvg(w, nullptr, &*graph, {left, oncoming}, demo);
  Parsed p;
  Parse(svg, &p);
  ASSERT_TRUE(p.ok);
  EXPECT_EQ(ByClass(p.doc, "polyline", "mode").size(), 9u);
  EXPECT_FALSE(ByClass(p.doc, "polygon", "intersection").empty());
  WriteFile(dir / "demo_intersection.svg", svg);
  MaybePng(dir / "demo_intersection.svg");
  std::cout << "pictures in " << dir << "\n";
}

}  // namespace
}  // namespace lanercnn::eval
