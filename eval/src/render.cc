// SVG pictures of forecasting windows (see render.h for the promises).
//
// Everything is written by hand into one string: the document is small, a
// fixed element order plus fixed-precision numbers is what makes the output
// byte-for-byte reproducible, and no XML library is needed to write it.
// Presentation attributes are used rather than CSS so that every SVG 1.1
// renderer (browsers, rsvg, Inkscape, GitHub's image proxy) draws it alike.
#include "render.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <numbers>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace lanercnn::eval {
namespace {

using mapdb::Box2;
using mapdb::Point2;
using mapdb::Polyline;

// ---- Layout and palette ------------------------------------------------------

constexpr double kDefaultWidthPx = 900;
constexpr double kDefaultMarginM = 15;
constexpr double kTitleBandPx = 54;
constexpr double kLegendRowPx = 22;
constexpr double kLegendPadPx = 10;
constexpr double kMinViewWidthM = 10;
constexpr double kMinAspect = 0.5;  // View height / width.
constexpr double kMaxAspect = 1.0;
constexpr double kDefaultLaneWidthM = 3.5;  // Road surface drawn when a lane has no boundaries.
constexpr int kContextTailSteps = 10;       // 1 s of history behind other actors.
constexpr int kLabelledModes = 3;
constexpr double kArrowSpacingPx = 90;      // Along the centreline, in the picture.

constexpr const char* kFont = "DejaVu Sans, Helvetica, Arial, sans-serif";
constexpr const char* kMapBackground = "#f4f4f1";
constexpr const char* kRoad = "#e0e0de";
constexpr const char* kRoadIntersection = "#f1e2bf";
constexpr const char* kBoundary = "#9e9e9a";
constexpr const char* kBoundaryIntersection = "#d9c69c";
constexpr const char* kCentre = "#b4b4b0";
constexpr const char* kCentreIntersection = "#cdb07a";
constexpr const char* kPast = "#1f2d3d";
constexpr const char* kTargetFill = "#2f6fdb";
constexpr const char* kTargetStroke = "#13305c";
constexpr const char* kGroundTruth = "#159947";
constexpr const char* kContextFill = "#c4c4c0";
constexpr const char* kContextStroke = "#77776f";
constexpr const char* kContextTail = "#8f8f88";
// Mode colours by rank; distinct from the ground truth's green and the target's blue.
constexpr const char* kModeColours[] = {"#e8590c", "#7048e8", "#d6336c",
                                        "#0c8599", "#f59f00", "#5c940d"};
constexpr size_t kNumModeColours = sizeof(kModeColours) / sizeof(kModeColours[0]);

// ---- Small helpers -----------------------------------------------------------

bool Finite(double v) { return std::isfinite(v); }
bool Finite(Point2 p) { return std::isfinite(p.x) && std::isfinite(p.y); }

// Two decimals everywhere: 0.01 px is far below what any renderer shows, and
// fixed precision is what makes the output reproducible across platforms.
std::string Num(double v) {
  if (!Finite(v)) v = 0.0;
  std::string s = absl::StrFormat("%.2f", v);
  if (s == "-0.00") s = "0.00";
  return s;
}

std::string Pt(Point2 p) { return absl::StrCat(Num(p.x), ",", Num(p.y)); }

void AppendReplacement(std::string& out) { out += "\xEF\xBF\xBD"; }  // U+FFFD

// XML-escapes `s` for text and attribute values. Bytes that would make the
// document ill-formed (control characters, broken UTF-8, U+FFFE/U+FFFF) are
// replaced rather than dropped, so the reader sees that something was there.
std::string Escape(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  size_t i = 0;
  const size_t n = s.size();
  while (i < n) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c < 0x80) {
      switch (c) {
        case '&': out += "&amp;"; break;
        case '<': out += "&lt;"; break;
        case '>': out += "&gt;"; break;
        case '"': out += "&quot;"; break;
        case '\'': out += "&apos;"; break;
        default:
          if (c < 0x20 && c != '\t' && c != '\n' && c != '\r') {
            AppendReplacement(out);
          } else {
            out += static_cast<char>(c);
          }
      }
      ++i;
      continue;
    }
    size_t len = 0;
    unsigned char lo = 0x80, hi = 0xBF;  // Allowed range of the second byte.
    if (c >= 0xC2 && c <= 0xDF) {
      len = 2;
    } else if (c >= 0xE0 && c <= 0xEF) {
      len = 3;
      if (c == 0xE0) lo = 0xA0;  // Overlong.
      if (c == 0xED) hi = 0x9F;  // Surrogates.
    } else if (c >= 0xF0 && c <= 0xF4) {
      len = 4;
      if (c == 0xF0) lo = 0x90;
      if (c == 0xF4) hi = 0x8F;
    }
    bool ok = len > 0 && i + len <= n;
    for (size_t k = 1; ok && k < len; ++k) {
      const auto b = static_cast<unsigned char>(s[i + k]);
      ok = k == 1 ? (b >= lo && b <= hi) : (b >= 0x80 && b <= 0xBF);
    }
    if (ok && len == 3 && c == 0xEF && static_cast<unsigned char>(s[i + 1]) == 0xBF &&
        static_cast<unsigned char>(s[i + 2]) >= 0xBE) {
      ok = false;  // U+FFFE, U+FFFF: not XML characters.
    }
    if (ok) {
      out.append(s.substr(i, len));
      i += len;
    } else {
      AppendReplacement(out);
      ++i;
    }
  }
  return out;
}

struct Sanitized {
  double width_px = kDefaultWidthPx;
  double margin_m = kDefaultMarginM;
  double radius_m = 0;
};

Sanitized Sanitize(const RenderOptions& o) {
  Sanitized s;
  if (Finite(o.width_px) && o.width_px > 0) s.width_px = std::clamp(o.width_px, 200.0, 20000.0);
  if (Finite(o.margin_m) && o.margin_m >= 0) s.margin_m = std::min(o.margin_m, 1e5);
  if (Finite(o.view_radius_m) && o.view_radius_m > 0) s.radius_m = std::min(o.view_radius_m, 1e6);
  return s;
}

struct BoxAccumulator {
  bool any = false;
  Box2 box;
  void Add(Point2 p) {
    if (!Finite(p)) return;
    if (!any) {
      box = {p.x, p.y, p.x, p.y};
      any = true;
      return;
    }
    box.min_x = std::min(box.min_x, p.x);
    box.min_y = std::min(box.min_y, p.y);
    box.max_x = std::max(box.max_x, p.x);
    box.max_y = std::max(box.max_y, p.y);
  }
  void Add(const Polyline& line) {
    for (const Point2& p : line) Add(p);
  }
};

Point2 XY(const input::GridState& s) { return {s.x, s.y}; }

// The present state of a track, when the window's bookkeeping is consistent.
const input::GridState* PresentOf(const input::Window& w, const input::WindowTrack& t) {
  const int i = w.past_steps - 1;
  if (i < 0 || static_cast<size_t>(i) >= t.steps.size()) return nullptr;
  const input::GridState& s = t.steps[static_cast<size_t>(i)];
  return s.valid && Finite(XY(s)) ? &s : nullptr;
}

// Indices of valid, in-range targets in window order, each once.
std::vector<int> TargetTracks(const input::Window& w) {
  std::vector<int> out;
  for (int i : w.target_indices) {
    if (i < 0 || static_cast<size_t>(i) >= w.tracks.size()) {
      out.push_back(-1);  // Keeps predictions[k] aligned with target_indices[k].
      continue;
    }
    out.push_back(i);
  }
  return out;
}

// ---- Legend layout (shared by the view and the drawing) ------------------------

enum class Swatch { kPast, kGroundTruth, kModes, kTarget, kContext, kLane, kIntersection };

struct LegendItem {
  Swatch swatch;
  const char* label;
  double x = 0;
  double row = 0;
};

constexpr double kSwatchPx = 30;
constexpr double kLegendFontPx = 12;

double TextWidthEstimate(std::string_view text, double font_px) {
  // A deterministic guess (no font metrics here): DejaVu Sans averages about
  // 0.51 em per Latin character; a little more leaves room for wider fonts.
  size_t code_points = 0;
  for (char ch : text) code_points += (static_cast<unsigned char>(ch) & 0xC0) != 0x80 ? 1 : 0;
  return static_cast<double>(code_points) * font_px * 0.54;
}

std::vector<LegendItem> LegendLayout(double width_px, bool show_context, double* height_px) {
  std::vector<LegendItem> items = {
      {Swatch::kPast, "past"},
      {Swatch::kGroundTruth, "ground truth"},
      {Swatch::kModes, "predicted modes (opacity \xE2\x88\x9D p)"},
      {Swatch::kTarget, "target"},
  };
  if (show_context) items.push_back({Swatch::kContext, "other actor"});
  items.push_back({Swatch::kLane, "lane"});
  items.push_back({Swatch::kIntersection, "intersection"});
  double x = 12;
  int row = 0;
  for (LegendItem& it : items) {
    const double w = kSwatchPx + 6 + TextWidthEstimate(it.label, kLegendFontPx);
    if (x > 12 && x + w > width_px - 12) {
      x = 12;
      ++row;
    }
    it.x = x;
    it.row = row;
    x += w + 14;
  }
  *height_px = 2 * kLegendPadPx + (row + 1) * kLegendRowPx;
  return items;
}

// ---- Geometry ----------------------------------------------------------------

// Liang-Barsky: the parameter range [t0, t1] of segment a->b inside `box`.
bool ClipParams(Point2 a, Point2 b, const Box2& box, double* t0, double* t1) {
  const double dx = b.x - a.x, dy = b.y - a.y;
  const double p[4] = {-dx, dx, -dy, dy};
  const double q[4] = {a.x - box.min_x, box.max_x - a.x, a.y - box.min_y, box.max_y - a.y};
  double lo = 0.0, hi = 1.0;
  for (int i = 0; i < 4; ++i) {
    if (p[i] == 0.0) {
      if (q[i] < 0.0) return false;
      continue;
    }
    const double r = q[i] / p[i];
    if (p[i] < 0.0) {
      if (r > hi) return false;
      lo = std::max(lo, r);
    } else {
      if (r < lo) return false;
      hi = std::min(hi, r);
    }
  }
  *t0 = lo;
  *t1 = hi;
  return true;
}

// The pieces of `line` inside `box`. A non-finite point breaks the line.
std::vector<Polyline> ClipPolyline(const Polyline& line, const Box2& box) {
  std::vector<Polyline> pieces;
  Polyline current;
  auto flush = [&] {
    if (current.size() >= 2) pieces.push_back(std::move(current));
    current.clear();
  };
  for (size_t i = 1; i < line.size(); ++i) {
    const Point2 a = line[i - 1], b = line[i];
    double t0 = 0, t1 = 0;
    if (!Finite(a) || !Finite(b) || !ClipParams(a, b, box, &t0, &t1)) {
      flush();
      continue;
    }
    const Point2 ca = t0 == 0.0 ? a : Point2{a.x + t0 * (b.x - a.x), a.y + t0 * (b.y - a.y)};
    const Point2 cb = t1 == 1.0 ? b : Point2{a.x + t1 * (b.x - a.x), a.y + t1 * (b.y - a.y)};
    if (t0 > 0.0) flush();  // Entered the box: a new piece starts here.
    if (current.empty()) current.push_back(ca);
    current.push_back(cb);
    if (t1 < 1.0) flush();  // Left the box.
  }
  flush();
  return pieces;
}

// Sutherland-Hodgman against the four sides of `box`.
Polyline ClipPolygon(Polyline poly, const Box2& box) {
  auto clip_side = [](const Polyline& in, auto inside, auto intersect) {
    Polyline out;
    if (in.empty()) return out;
    Point2 prev = in.back();
    bool prev_in = inside(prev);
    for (const Point2& cur : in) {
      const bool cur_in = inside(cur);
      if (cur_in != prev_in) out.push_back(intersect(prev, cur));
      if (cur_in) out.push_back(cur);
      prev = cur;
      prev_in = cur_in;
    }
    return out;
  };
  auto at_x = [](double x) {
    return [x](Point2 a, Point2 b) {
      const double t = (x - a.x) / (b.x - a.x);
      return Point2{x, a.y + t * (b.y - a.y)};
    };
  };
  auto at_y = [](double y) {
    return [y](Point2 a, Point2 b) {
      const double t = (y - a.y) / (b.y - a.y);
      return Point2{a.x + t * (b.x - a.x), y};
    };
  };
  poly = clip_side(poly, [&](Point2 p) { return p.x >= box.min_x; }, at_x(box.min_x));
  poly = clip_side(poly, [&](Point2 p) { return p.x <= box.max_x; }, at_x(box.max_x));
  poly = clip_side(poly, [&](Point2 p) { return p.y >= box.min_y; }, at_y(box.min_y));
  poly = clip_side(poly, [&](Point2 p) { return p.y <= box.max_y; }, at_y(box.max_y));
  return poly;
}

double Dist(Point2 a, Point2 b) { return std::hypot(b.x - a.x, b.y - a.y); }

bool AllFinite(const Polyline& line) {
  return std::all_of(line.begin(), line.end(), [](Point2 p) { return Finite(p); });
}

// Lane surface from the two boundaries. Maps do not always draw both bounds in
// the driving direction, so the right bound is appended in whichever order
// closes the ring with the shorter edges (the other order makes a bow tie).
Polyline SurfaceRing(const mapdb::Lane& lane) {
  const Polyline& l = lane.left_boundary;
  const Polyline& r = lane.right_boundary;
  if (l.size() < 2 || r.size() < 2 || !AllFinite(l) || !AllFinite(r)) return {};
  Polyline ring = l;
  const double reversed = Dist(l.back(), r.back()) + Dist(r.front(), l.front());
  const double forward = Dist(l.back(), r.front()) + Dist(r.back(), l.front());
  if (reversed <= forward) {
    ring.insert(ring.end(), r.rbegin(), r.rend());
  } else {
    ring.insert(ring.end(), r.begin(), r.end());
  }
  return ring;
}

// The lanes to draw, in one form whichever graph they came from.
struct DrawLane {
  Polyline centre;
  Polyline left, right;  // Empty without boundaries.
  Polyline ring;         // Surface polygon; empty without boundaries.
  bool intersection = false;
};

std::vector<DrawLane> CollectLanes(const mapdb::RegionGraph* region, const mapdb::LaneGraph* full) {
  std::vector<DrawLane> out;
  if (full != nullptr) {
    out.reserve(full->lanes.size());
    for (const mapdb::Lane& lane : full->lanes) {
      DrawLane d;
      d.centre = lane.centerline;
      d.left = lane.left_boundary;
      d.right = lane.right_boundary;
      d.ring = SurfaceRing(lane);
      d.intersection = lane.attributes.is_intersection;
      out.push_back(std::move(d));
    }
    return out;
  }
  if (region == nullptr) return out;
  const auto& segs = region->segments();
  for (const mapdb::RegionLane& lane : region->lanes()) {
    // A region may hold a lane only in part (or in several parts where it
    // leaves and re-enters the box): a gap in index_in_lane starts a new line.
    DrawLane d;
    d.intersection = lane.attributes.is_intersection;
    int32_t prev_index = -2;
    for (int32_t si : lane.segments) {
      if (si < 0 || static_cast<size_t>(si) >= segs.size()) continue;
      const mapdb::RegionSegment& s = segs[static_cast<size_t>(si)];
      if (s.index_in_lane != prev_index + 1 && !d.centre.empty()) {
        out.push_back(d);
        d.centre.clear();
      }
      if (d.centre.empty()) d.centre.push_back(s.start);
      d.centre.push_back(s.end);
      prev_index = s.index_in_lane;
    }
    if (d.centre.size() >= 2) out.push_back(std::move(d));
  }
  return out;
}

bool LaneMayTouch(const DrawLane& lane, const Box2& box) {
  BoxAccumulator acc;
  acc.Add(lane.centre);
  acc.Add(lane.left);
  acc.Add(lane.right);
  return acc.any && acc.box.Intersects(box);
}

struct Dims {
  double length;
  double width;
};

Dims DefaultDims(input::ActorType t) {
  switch (t) {
    case input::ActorType::kPedestrian: return {0.7, 0.7};
    case input::ActorType::kCyclist: return {1.8, 0.7};
    case input::ActorType::kMotorcyclist: return {2.2, 0.9};
    case input::ActorType::kBus: return {12.0, 2.6};
    case input::ActorType::kTruck: return {8.0, 2.5};
    case input::ActorType::kVehicle:
    case input::ActorType::kUnknown: break;
  }
  return {4.5, 1.8};
}

Dims DimsOf(const input::WindowTrack& t) {
  Dims d = DefaultDims(t.type);
  if (t.length && Finite(*t.length) && *t.length > 0.05 && *t.length < 100) d.length = *t.length;
  if (t.width && Finite(*t.width) && *t.width > 0.05 && *t.width < 20) d.width = *t.width;
  return d;
}

// Heading at the present: the state's own, else its velocity's direction,
// else the last displacement of at least 0.3 m (a parked car keeps 0).
double HeadingOf(const input::Window& w, const input::WindowTrack& t) {
  const input::GridState* s = PresentOf(w, t);
  if (s == nullptr) return 0.0;
  if (s->heading && Finite(*s->heading)) return *s->heading;
  if (s->vx && s->vy && Finite(*s->vx) && Finite(*s->vy) && std::hypot(*s->vx, *s->vy) > 0.5) {
    return std::atan2(*s->vy, *s->vx);
  }
  for (int i = w.past_steps - 2; i >= 0; --i) {
    const input::GridState& e = t.steps[static_cast<size_t>(i)];
    if (!e.valid || !Finite(XY(e))) continue;
    if (Dist(XY(e), XY(*s)) >= 0.3) return std::atan2(s->y - e.y, s->x - e.x);
  }
  return 0.0;
}

Polyline BoxCorners(Point2 c, double heading, Dims d) {
  const double ch = std::cos(heading), sh = std::sin(heading);
  const double hl = d.length / 2, hw = d.width / 2;
  auto at = [&](double u, double v) { return Point2{c.x + u * ch - v * sh, c.y + u * sh + v * ch}; };
  return {at(hl, hw), at(-hl, hw), at(-hl, -hw), at(hl, -hw)};
}

// Runs of consecutive valid steps in [from, to) as polylines.
std::vector<Polyline> ValidRuns(const input::WindowTrack& t, int from, int to) {
  std::vector<Polyline> runs;
  Polyline cur;
  from = std::max(from, 0);
  to = std::min(to, static_cast<int>(t.steps.size()));
  for (int i = from; i < to; ++i) {
    const input::GridState& s = t.steps[static_cast<size_t>(i)];
    if (s.valid && Finite(XY(s))) {
      cur.push_back(XY(s));
    } else if (!cur.empty()) {
      runs.push_back(std::move(cur));
      cur.clear();
    }
  }
  if (!cur.empty()) runs.push_back(std::move(cur));
  return runs;
}

// ---- Writing -----------------------------------------------------------------

// Far-off points are pinned a long way outside the picture: the clip path
// hides them either way, and a 300-digit coordinate would bloat the file.
Point2 ToPx(const RenderView& view, Point2 world) {
  const Point2 p = view.ToPixel(world);
  return {std::clamp(p.x, -1e6, 1e6), std::clamp(p.y, -1e6, 1e6)};
}

class Writer {
 public:
  explicit Writer(const RenderView& view) : view_(view) {}
  std::string& out() { return out_; }
  std::string Px(Point2 world) const { return Pt(ToPx(view_, world)); }
  std::string Points(const Polyline& world) const {
    std::string s;
    for (size_t i = 0; i < world.size(); ++i) {
      if (i > 0) s += ' ';
      s += Px(world[i]);
    }
    return s;
  }
  void Line(const std::string& cls, const Polyline& world, const std::string& attrs) {
    if (world.size() < 2) return;
    absl::StrAppend(&out_, "<polyline class=\"", cls, "\" points=\"", Points(world), "\"", attrs,
                    "/>\n");
  }
  void Polygon(const std::string& cls, const Polyline& world, const std::string& attrs) {
    if (world.size() < 3) return;
    absl::StrAppend(&out_, "<polygon class=\"", cls, "\" points=\"", Points(world), "\"", attrs,
                    "/>\n");
  }
  // Text with a white halo drawn underneath, so labels stay legible over lines
  // (paint-order would do this in one element but is SVG 2).
  void HaloText(const std::string& cls, Point2 px, const std::string& anchor, double size,
                const std::string& fill, const std::string& weight, const std::string& text) {
    const std::string common =
        absl::StrCat(" x=\"", Num(px.x), "\" y=\"", Num(px.y), "\" font-size=\"", Num(size),
                     "\" text-anchor=\"", anchor, "\" font-weight=\"", weight, "\"");
    const std::string escaped = Escape(text);
    absl::StrAppend(&out_, "<text class=\"", cls, "-halo\"", common,
                    " fill=\"#ffffff\" stroke=\"#ffffff\" stroke-width=\"3\" "
                    "stroke-linejoin=\"round\" opacity=\"0.85\">",
                    escaped, "</text>\n");
    absl::StrAppend(&out_, "<text class=\"", cls, "\"", common, " fill=\"", fill, "\">", escaped,
                    "</text>\n");
  }

 private:
  const RenderView& view_;
  std::string out_;
};

// Chevrons along a clipped centreline piece, spaced evenly in the picture so
// the density is the same at every zoom.
void DirectionArrows(Writer& w, const RenderView& view, const Polyline& piece, const std::string& cls,
                     const std::string& colour) {
  Polyline px;
  px.reserve(piece.size());
  for (const Point2& p : piece) px.push_back(ToPx(view, p));
  double next = kArrowSpacingPx / 2;
  double walked = 0;
  for (size_t i = 1; i < px.size(); ++i) {
    const double len = Dist(px[i - 1], px[i]);
    if (len <= 1e-9) continue;
    const double ux = (px[i].x - px[i - 1].x) / len, uy = (px[i].y - px[i - 1].y) / len;
    while (next <= walked + len) {
      const double t = next - walked;
      const Point2 c{px[i - 1].x + ux * t, px[i - 1].y + uy * t};
      const Point2 tip{c.x + ux * 3.5, c.y + uy * 3.5};
      const Point2 a{c.x - ux * 2.5 - uy * 3.0, c.y - uy * 2.5 + ux * 3.0};
      const Point2 b{c.x - ux * 2.5 + uy * 3.0, c.y - uy * 2.5 - ux * 3.0};
      absl::StrAppend(&w.out(), "<polyline class=\"", cls, "\" points=\"", Pt(a), " ", Pt(tip),
                      " ", Pt(b), "\" stroke=\"", colour, "\"/>\n");
      next += kArrowSpacingPx;
    }
    walked += len;
  }
}

double NiceScaleLength(double scale_px_per_m) {
  static constexpr double kNice[] = {1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, 2000, 5000, 10000};
  double best = kNice[0];
  for (double v : kNice) {
    if (v * scale_px_per_m <= 150) best = v;
  }
  return best;
}

std::string Plural(size_t n, const std::string& one, const std::string& many) {
  return absl::StrCat(n, " ", n == 1 ? one : many);
}

}  // namespace

RenderView ComputeRenderView(const input::Window& window,
                             const std::vector<MultiModalPrediction>& predictions,
                             const RenderOptions& options) {
  const Sanitized o = Sanitize(options);
  const std::vector<int> targets = TargetTracks(window);

  // The point the view centres on in radius mode: the first target's present,
  // else any actor's.
  std::optional<Point2> anchor;
  for (int ti : targets) {
    if (ti < 0) continue;
    if (const auto* s = PresentOf(window, window.tracks[static_cast<size_t>(ti)])) {
      anchor = XY(*s);
      break;
    }
  }

  Box2 box;
  if (o.radius_m > 0) {
    if (!anchor) {
      for (const auto& t : window.tracks) {
        if (const auto* s = PresentOf(window, t)) {
          anchor = XY(*s);
          break;
        }
      }
    }
    box = Box2::Around(anchor.value_or(Point2{}), o.radius_m);
  } else {
    BoxAccumulator acc;
    for (size_t k = 0; k < targets.size(); ++k) {
      if (targets[k] < 0) continue;
      for (const auto& s : window.tracks[static_cast<size_t>(targets[k])].steps) {
        if (s.valid) acc.Add(XY(s));
      }
      if (k < predictions.size()) {
        for (const Trajectory& m : predictions[k].modes) acc.Add(m);
      }
    }
    if (!acc.any) {
      for (const auto& t : window.tracks) {
        if (const auto* s = PresentOf(window, t)) acc.Add(XY(*s));
      }
    }
    if (!acc.any) acc.Add(Point2{});
    box = acc.box;
    box.min_x -= o.margin_m;
    box.min_y -= o.margin_m;
    box.max_x += o.margin_m;
    box.max_y += o.margin_m;
  }

  double w = box.max_x - box.min_x, h = box.max_y - box.min_y;
  if (!Finite(w) || !Finite(h)) {  // Coordinates near the double range.
    box = Box2::Around(Point2{}, 25);
    w = h = 50;
  }
  const double cx = 0.5 * (box.min_x + box.max_x), cy = 0.5 * (box.min_y + box.max_y);
  w = std::max(w, kMinViewWidthM);
  h = std::max(h, kMinAspect * w);
  if (h > kMaxAspect * w) w = h / kMaxAspect;
  box = {cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2};

  RenderView view;
  view.world = box;
  view.width_px = o.width_px;
  view.scale_px_per_m = o.width_px / w;
  view.map_top_px = kTitleBandPx;
  view.map_height_px = h * view.scale_px_per_m;
  double legend_px = 0;
  LegendLayout(o.width_px, options.show_context_actors, &legend_px);
  view.height_px = view.map_top_px + view.map_height_px + legend_px;
  return view;
}

std::string RenderWindowSvg(const input::Window& window, const mapdb::RegionGraph* lanes_or_null,
                            const mapdb::LaneGraph* full_lanes_or_null,
                            const std::vector<MultiModalPrediction>& predictions,
                            const RenderOptions& options) {
  const RenderView view = ComputeRenderView(window, predictions, options);
  const std::vector<int> targets = TargetTracks(window);
  std::vector<bool> is_target(window.tracks.size(), false);
  for (int ti : targets) {
    if (ti >= 0) is_target[static_cast<size_t>(ti)] = true;
  }
  Writer w(view);
  std::string& out = w.out();
  const double W = view.width_px, H = view.height_px;
  const double map_bottom = view.map_top_px + view.map_height_px;

  absl::StrAppend(&out, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n",
                  "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"", Num(W),
                  "\" height=\"", Num(H), "\" viewBox=\"0 0 ", Num(W), " ", Num(H),
                  "\" font-family=\"", kFont, "\">\n");
  absl::StrAppend(&out, "<title>", Escape(window.id), "</title>\n");
  absl::StrAppend(&out, "<defs><clipPath id=\"map-clip\"><rect x=\"0\" y=\"", Num(view.map_top_px),
                  "\" width=\"", Num(W), "\" height=\"", Num(view.map_height_px),
                  "\"/></clipPath></defs>\n");
  absl::StrAppend(&out, "<rect width=\"", Num(W), "\" height=\"", Num(H), "\" fill=\"#ffffff\"/>\n");
  absl::StrAppend(&out, "<g clip-path=\"url(#map-clip)\">\n");
  absl::StrAppend(&out, "<rect x=\"0\" y=\"", Num(view.map_top_px), "\" width=\"", Num(W),
                  "\" height=\"", Num(view.map_height_px), "\" fill=\"", kMapBackground, "\"/>\n");

  // ---- Lanes. Geometry is clipped to the view plus a little slack, so lines
  // run cleanly off the edge; the clip path trims the rest exactly.
  const double slack = 4.0;
  const Box2 clip{view.world.min_x - slack, view.world.min_y - slack, view.world.max_x + slack,
                  view.world.max_y + slack};
  std::vector<DrawLane> lanes = CollectLanes(lanes_or_null, full_lanes_or_null);
  lanes.erase(std::remove_if(lanes.begin(), lanes.end(),
                             [&](const DrawLane& l) { return !LaneMayTouch(l, clip); }),
              lanes.end());
  // Plain lanes first: intersection surfaces overlap them and should show.
  std::stable_partition(lanes.begin(), lanes.end(), [](const DrawLane& l) { return !l.intersection; });

  const std::string lane_px = Num(kDefaultLaneWidthM * view.scale_px_per_m);
  absl::StrAppend(&out, "<g class=\"lanes\">\n");
  for (const DrawLane& l : lanes) {
    const char* fill = l.intersection ? kRoadIntersection : kRoad;
    const std::string cls = l.intersection ? "lane-surface intersection" : "lane-surface";
    if (!l.ring.empty()) {
      w.Polygon(cls, ClipPolygon(l.ring, clip), absl::StrCat(" fill=\"", fill, "\" stroke=\"", fill,
                                                             "\" stroke-width=\"0.5\""));
    } else {
      for (const Polyline& piece : ClipPolyline(l.centre, clip)) {
        w.Line(cls, piece,
               absl::StrCat(" fill=\"none\" stroke=\"", fill, "\" stroke-width=\"", lane_px,
                            "\" stroke-linejoin=\"round\""));
      }
    }
  }
  if (options.show_lane_boundaries) {
    for (const DrawLane& l : lanes) {
      // Junctions have few painted lines, and every connector's bounds
      // crossing there would bury the trajectories: draw them faintly.
      const std::string cls = l.intersection ? "lane-boundary intersection" : "lane-boundary";
      const std::string attrs =
          l.intersection
              ? absl::StrCat(" fill=\"none\" stroke=\"", kBoundaryIntersection,
                             "\" stroke-width=\"0.6\"")
              : absl::StrCat(" fill=\"none\" stroke=\"", kBoundary, "\" stroke-width=\"0.9\"");
      for (const Polyline* b : {&l.left, &l.right}) {
        for (const Polyline& piece : ClipPolyline(*b, clip)) {
          w.Line(cls, piece, attrs);
        }
      }
    }
  }
  for (const DrawLane& l : lanes) {
    const char* colour = l.intersection ? kCentreIntersection : kCentre;
    const std::string cls = l.intersection ? "lane-centre intersection" : "lane-centre";
    const std::string arrow_cls = l.intersection ? "lane-arrow intersection" : "lane-arrow";
    for (const Polyline& piece : ClipPolyline(l.centre, clip)) {
      w.Line(cls, piece,
             absl::StrCat(" fill=\"none\" stroke=\"", colour,
                          "\" stroke-width=\"1\" stroke-dasharray=\"5 4\""));
      absl::StrAppend(&out, "<g fill=\"none\" stroke-width=\"1.3\" stroke-linecap=\"round\" "
                            "stroke-linejoin=\"round\">\n");
      DirectionArrows(w, view, piece, arrow_cls, colour);
      absl::StrAppend(&out, "</g>\n");
    }
  }
  absl::StrAppend(&out, "</g>\n");

  // ---- Other actors: underneath the targets, in grey.
  if (options.show_context_actors) {
    absl::StrAppend(&out, "<g class=\"context\">\n");
    for (size_t i = 0; i < window.tracks.size(); ++i) {
      if (is_target[i]) continue;
      const input::WindowTrack& t = window.tracks[i];
      const input::GridState* s = PresentOf(window, t);
      if (s == nullptr) continue;
      for (const Polyline& run : ValidRuns(t, window.past_steps - 1 - kContextTailSteps,
                                           window.past_steps)) {
        w.Line("context-tail", run,
               absl::StrCat(" fill=\"none\" stroke=\"", kContextTail,
                            "\" stroke-width=\"1.6\" stroke-linecap=\"round\" "
                            "stroke-linejoin=\"round\" stroke-opacity=\"0.8\""));
      }
      absl::StrAppend(&out, "<polygon class=\"context-box\" points=\"",
                      w.Points(BoxCorners(XY(*s), HeadingOf(window, t), DimsOf(t))), "\" fill=\"",
                      kContextFill, "\" stroke=\"", kContextStroke,
                      "\" stroke-width=\"1\"><title>", Escape(t.id), " (",
                      Escape(input::ActorTypeName(t.type)), ")</title></polygon>\n");
    }
    absl::StrAppend(&out, "</g>\n");
  }

  // ---- Ground truth, then the modes above it, then the history and the box
  // on top: the present must never be hidden by a prediction.
  absl::StrAppend(&out, "<g class=\"ground-truths\">\n");
  for (int ti : targets) {
    if (ti < 0) continue;
    const input::WindowTrack& t = window.tracks[static_cast<size_t>(ti)];
    const int present = window.past_steps - 1;
    // Start at the present (when valid) so the dashes join the history.
    for (const Polyline& run :
         ValidRuns(t, PresentOf(window, t) != nullptr ? present : present + 1,
                   window.past_steps + window.future_steps)) {
      if (run.size() < 2) continue;
      absl::StrAppend(&out, "<polyline class=\"ground-truth\" points=\"", w.Points(run),
                      "\" fill=\"none\" stroke=\"", kGroundTruth,
                      "\" stroke-width=\"2.4\" stroke-dasharray=\"7 4\" "
                      "stroke-linecap=\"round\" stroke-linejoin=\"round\"><title>",
                      Escape(t.id), " ground truth</title></polyline>\n");
    }
  }
  absl::StrAppend(&out, "</g>\n");

  struct Label {
    Point2 end;  // Pixel of the mode's last point.
    size_t rank;
    std::string text;
    std::string colour;
  };
  std::vector<Label> mode_labels;
  absl::StrAppend(&out, "<g class=\"predictions\">\n");
  for (size_t k = 0; k < targets.size() && k < predictions.size(); ++k) {
    if (targets[k] < 0) continue;
    const input::WindowTrack& t = window.tracks[static_cast<size_t>(targets[k])];
    const MultiModalPrediction& pred = predictions[k];
    const size_t m = pred.modes.size();
    std::vector<double> p(m, 0.0);
    double p_max = 0, p_sum = 0;
    for (size_t j = 0; j < m; ++j) {
      if (j < pred.probabilities.size() && Finite(pred.probabilities[j]) &&
          pred.probabilities[j] > 0) {
        p[j] = pred.probabilities[j];
      }
      p_max = std::max(p_max, p[j]);
      p_sum += p[j];
    }
    // Rank by probability (ties: the predictor's order), so colours and labels
    // follow the scores even if a predictor forgot to sort.
    std::vector<size_t> rank(m);
    for (size_t j = 0; j < m; ++j) rank[j] = j;
    std::stable_sort(rank.begin(), rank.end(), [&](size_t a, size_t b) { return p[a] > p[b]; });
    const input::GridState* present = PresentOf(window, t);
    // Least likely first, so the best mode is drawn on top.
    for (size_t r = m; r-- > 0;) {
      const size_t j = rank[r];
      const double rel = p_max > 0 ? p[j] / p_max : 1.0 / static_cast<double>(r + 1);
      const std::string opacity = Num(0.15 + 0.85 * rel);
      const char* colour = kModeColours[r % kNumModeColours];
      Polyline line;
      if (present != nullptr) line.push_back(XY(*present));
      for (const Point2& q : pred.modes[j]) {
        if (Finite(q)) line.push_back(q);
      }
      if (line.empty()) continue;
      const double shown_p = p_sum > 0 ? p[j] / p_sum : 0.0;
      if (line.size() >= 2) {
        absl::StrAppend(&out, "<polyline class=\"mode\" points=\"", w.Points(line),
                        "\" fill=\"none\" stroke=\"", colour, "\" stroke-opacity=\"", opacity,
                        "\" stroke-width=\"2.4\" stroke-linecap=\"round\" "
                        "stroke-linejoin=\"round\"><title>",
                        Escape(t.id), " mode ", r + 1, ", p = ", Num(shown_p),
                        "</title></polyline>\n");
      }
      const Point2 end = ToPx(view, line.back());
      absl::StrAppend(&out, "<circle class=\"mode-end\" cx=\"", Num(end.x), "\" cy=\"", Num(end.y),
                      "\" r=\"3.6\" fill=\"", colour, "\" fill-opacity=\"", opacity,
                      "\" stroke=\"#ffffff\" stroke-width=\"0.8\"/>\n");
      if (r < static_cast<size_t>(kLabelledModes) && p_sum > 0) {
        mode_labels.push_back({end, r, absl::StrFormat("%.0f%%", 100.0 * shown_p), colour});
      }
    }
  }
  absl::StrAppend(&out, "</g>\n");

  absl::StrAppend(&out, "<g class=\"targets\">\n");
  struct TargetLabel {
    Point2 px;
    std::string id;
  };
  std::vector<TargetLabel> target_labels;
  for (int ti : targets) {
    if (ti < 0) continue;
    const input::WindowTrack& t = window.tracks[static_cast<size_t>(ti)];
    for (const Polyline& run : ValidRuns(t, 0, window.past_steps)) {
      w.Line("target-past", run,
             absl::StrCat(" fill=\"none\" stroke=\"", kPast,
                          "\" stroke-width=\"2.2\" stroke-linecap=\"round\" "
                          "stroke-linejoin=\"round\""));
      absl::StrAppend(&out, "<g fill=\"", kPast, "\">\n");
      for (const Point2& q : run) {
        const Point2 px = ToPx(view, q);
        absl::StrAppend(&out, "<circle class=\"target-past-dot\" cx=\"", Num(px.x), "\" cy=\"",
                        Num(px.y), "\" r=\"1.9\"/>\n");
      }
      absl::StrAppend(&out, "</g>\n");
    }
    const input::GridState* s = PresentOf(window, t);
    if (s == nullptr) continue;
    const Polyline corners = BoxCorners(XY(*s), HeadingOf(window, t), DimsOf(t));
    absl::StrAppend(&out, "<polygon class=\"target-box\" points=\"", w.Points(corners),
                    "\" fill=\"", kTargetFill, "\" stroke=\"", kTargetStroke,
                    "\" stroke-width=\"1.2\" stroke-linejoin=\"round\"><title>", Escape(t.id), " (",
                    Escape(input::ActorTypeName(t.type)), ")</title></polygon>\n");
    // A tick at the front edge, so the heading reads at a glance.
    const Point2 front{(corners[0].x + corners[3].x) / 2, (corners[0].y + corners[3].y) / 2};
    const Point2 c = XY(*s);
    const Point2 mid{(front.x * 3 + c.x) / 4, (front.y * 3 + c.y) / 4};
    absl::StrAppend(&out, "<line class=\"target-heading\" x1=\"", Num(ToPx(view, mid).x),
                    "\" y1=\"", Num(ToPx(view, mid).y), "\" x2=\"", Num(ToPx(view, front).x),
                    "\" y2=\"", Num(ToPx(view, front).y),
                    "\" stroke=\"#ffffff\" stroke-width=\"1.6\" stroke-linecap=\"round\"/>\n");
    double top = ToPx(view, corners[0]).y;
    for (const Point2& q : corners) top = std::min(top, ToPx(view, q).y);
    target_labels.push_back({Point2{ToPx(view, c).x, top - 6}, t.id});
  }
  absl::StrAppend(&out, "</g>\n");

  // Labels last, above every line.
  absl::StrAppend(&out, "<g class=\"labels\">\n");
  {
    // Greedy placement: target labels where they belong, then mode labels,
    // most likely first, at the first spot around the end point that does not
    // cover a label already placed (estimated extents; deterministic).
    std::vector<Box2> taken;
    auto extent = [](Point2 at, const std::string& anchor, const std::string& text) {
      const double wd = TextWidthEstimate(text, 11) * 1.1;  // Bold.
      const double x0 = anchor == "start" ? at.x : anchor == "end" ? at.x - wd : at.x - wd / 2;
      return Box2{x0 - 1, at.y - 10, x0 + wd + 1, at.y + 2};
    };
    for (const TargetLabel& l : target_labels) {
      taken.push_back(extent(l.px, "middle", l.id));
      w.HaloText("target-label", l.px, "middle", 11, kTargetStroke, "bold", l.id);
    }
    std::stable_sort(mode_labels.begin(), mode_labels.end(),
                     [](const Label& a, const Label& b) { return a.rank < b.rank; });
    struct Spot {
      double dx, dy;
      const char* anchor;
    };
    static constexpr Spot kSpots[] = {{6, -5, "start"},  {6, 13, "start"}, {-6, -5, "end"},
                                      {-6, 13, "end"},   {6, -17, "start"}, {6, 25, "start"},
                                      {-6, -17, "end"},  {-6, 25, "end"}};
    for (const Label& l : mode_labels) {
      const Spot* chosen = &kSpots[0];
      for (const Spot& spot : kSpots) {
        const Box2 b = extent({l.end.x + spot.dx, l.end.y + spot.dy}, spot.anchor, l.text);
        if (std::none_of(taken.begin(), taken.end(), [&](const Box2& o) { return o.Intersects(b); })) {
          chosen = &spot;
          break;
        }
      }
      const Point2 at{l.end.x + chosen->dx, l.end.y + chosen->dy};
      taken.push_back(extent(at, chosen->anchor, l.text));
      w.HaloText("mode-label", at, chosen->anchor, 11, l.colour, "bold", l.text);
    }
  }
  absl::StrAppend(&out, "</g>\n");
  absl::StrAppend(&out, "</g>\n");  // End of the clipped map.

  // ---- Scale bar and north arrow, bottom left of the map.
  {
    const double len_m = NiceScaleLength(view.scale_px_per_m);
    const double len_px = len_m * view.scale_px_per_m;
    const double x0 = 14, y0 = map_bottom - 14;
    absl::StrAppend(&out, "<g class=\"scale-bar\">\n");
    absl::StrAppend(&out, "<rect x=\"", Num(x0 - 8), "\" y=\"", Num(y0 - 24), "\" width=\"",
                    Num(len_px + 52), "\" height=\"", Num(32),
                    "\" rx=\"3\" fill=\"#ffffff\" fill-opacity=\"0.85\" stroke=\"#cfcfca\"/>\n");
    absl::StrAppend(&out, "<polyline points=\"", Pt({x0, y0 - 5}), " ", Pt({x0, y0}), " ",
                    Pt({x0 + len_px, y0}), " ", Pt({x0 + len_px, y0 - 5}),
                    "\" fill=\"none\" stroke=\"#333333\" stroke-width=\"1.6\"/>\n");
    absl::StrAppend(&out, "<text x=\"", Num(x0 + len_px / 2), "\" y=\"", Num(y0 - 8),
                    "\" font-size=\"11\" text-anchor=\"middle\" fill=\"#333333\">",
                    absl::StrFormat("%.0f m", len_m), "</text>\n");
    const double nx = x0 + len_px + 24;
    absl::StrAppend(&out, "<polygon points=\"", Pt({nx, y0 - 19}), " ", Pt({nx - 4.5, y0 - 9}), " ",
                    Pt({nx + 4.5, y0 - 9}), "\" fill=\"#333333\"/>\n");
    absl::StrAppend(&out, "<text x=\"", Num(nx), "\" y=\"", Num(y0 + 2),
                    "\" font-size=\"10\" text-anchor=\"middle\" fill=\"#333333\">N</text>\n");
    absl::StrAppend(&out, "</g>\n");
  }
  absl::StrAppend(&out, "<rect x=\"0.5\" y=\"", Num(view.map_top_px + 0.5), "\" width=\"",
                  Num(W - 1), "\" height=\"", Num(view.map_height_px - 1),
                  "\" fill=\"none\" stroke=\"#cfcfca\"/>\n");

  // ---- Title band.
  {
    size_t others = 0;
    for (size_t i = 0; i < window.tracks.size(); ++i) {
      if (!is_target[i]) ++others;
    }
    size_t n_targets = 0;
    for (int ti : targets) n_targets += ti >= 0 ? 1 : 0;
    const std::string headline =
        options.title.empty() ? (window.id.empty() ? std::string("window") : window.id)
                              : options.title;
    std::string sub = absl::StrCat("window ", window.id.empty() ? "(no id)" : window.id);
    if (!window.source.empty()) absl::StrAppend(&sub, "  \xC2\xB7  ", window.source);
    if (!window.map_id.empty()) absl::StrAppend(&sub, "  \xC2\xB7  map ", window.map_id);
    absl::StrAppend(&sub, "  \xC2\xB7  t = ", Num(window.present_time), " s  \xC2\xB7  ",
                    Plural(n_targets, "target", "targets"), ", ",
                    Plural(others, "other actor", "other actors"));
    absl::StrAppend(&out, "<g class=\"title\">\n<text x=\"12\" y=\"24\" font-size=\"16\" "
                          "font-weight=\"bold\" fill=\"#222222\">",
                    Escape(headline), "</text>\n<text x=\"12\" y=\"43\" font-size=\"11.5\" "
                                      "fill=\"#666666\">",
                    Escape(sub), "</text>\n</g>\n");
  }

  // ---- Legend band.
  {
    double legend_px = 0;
    const std::vector<LegendItem> items = LegendLayout(W, options.show_context_actors, &legend_px);
    absl::StrAppend(&out, "<g class=\"legend\" font-size=\"", Num(kLegendFontPx),
                    "\" fill=\"#333333\">\n");
    for (const LegendItem& it : items) {
      const double y = map_bottom + kLegendPadPx + it.row * kLegendRowPx + kLegendRowPx / 2;
      const double x = it.x;
      switch (it.swatch) {
        case Swatch::kPast:
          absl::StrAppend(&out, "<polyline points=\"", Pt({x, y}), " ", Pt({x + kSwatchPx, y}),
                          "\" fill=\"none\" stroke=\"", kPast, "\" stroke-width=\"2.2\"/>\n");
          for (int d = 0; d < 4; ++d) {
            absl::StrAppend(&out, "<circle cx=\"", Num(x + 3 + d * 8), "\" cy=\"", Num(y),
                            "\" r=\"1.9\" fill=\"", kPast, "\"/>\n");
          }
          break;
        case Swatch::kGroundTruth:
          absl::StrAppend(&out, "<polyline points=\"", Pt({x, y}), " ", Pt({x + kSwatchPx, y}),
                          "\" fill=\"none\" stroke=\"", kGroundTruth,
                          "\" stroke-width=\"2.4\" stroke-dasharray=\"7 4\"/>\n");
          break;
        case Swatch::kModes:
          for (int r = 0; r < 3; ++r) {
            const double yy = y - 5 + r * 5;
            absl::StrAppend(&out, "<polyline points=\"", Pt({x, yy}), " ", Pt({x + kSwatchPx, yy}),
                            "\" fill=\"none\" stroke=\"", kModeColours[r], "\" stroke-opacity=\"",
                            Num(1.0 - 0.3 * r), "\" stroke-width=\"2.4\"/>\n");
          }
          break;
        case Swatch::kTarget:
        case Swatch::kContext: {
          const bool target = it.swatch == Swatch::kTarget;
          absl::StrAppend(&out, "<rect x=\"", Num(x + 5), "\" y=\"", Num(y - 4.5), "\" width=\"20\" "
                                "height=\"9\" fill=\"", target ? kTargetFill : kContextFill,
                          "\" stroke=\"", target ? kTargetStroke : kContextStroke, "\"/>\n");
          break;
        }
        case Swatch::kLane:
        case Swatch::kIntersection: {
          const bool inter = it.swatch == Swatch::kIntersection;
          absl::StrAppend(&out, "<rect x=\"", Num(x), "\" y=\"", Num(y - 6), "\" width=\"",
                          Num(kSwatchPx), "\" height=\"12\" fill=\"",
                          inter ? kRoadIntersection : kRoad, "\"/>\n");
          absl::StrAppend(&out, "<polyline points=\"", Pt({x + 2, y}), " ", Pt({x + kSwatchPx - 2, y}),
                          "\" fill=\"none\" stroke=\"", inter ? kCentreIntersection : kCentre,
                          "\" stroke-dasharray=\"5 4\"/>\n");
          break;
        }
      }
      absl::StrAppend(&out, "<text x=\"", Num(x + kSwatchPx + 6), "\" y=\"", Num(y + 4), "\">",
                      Escape(it.label), "</text>\n");
    }
    absl::StrAppend(&out, "</g>\n");
  }

  absl::StrAppend(&out, "</svg>\n");
  return out;
}

}  // namespace lanercnn::eval
