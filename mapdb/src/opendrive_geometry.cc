// OpenDRIVE reference-line maths (see opendrive_geometry.h for the promises).
#include "opendrive_geometry.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <utility>

namespace lanercnn::mapdb::opendrive {
namespace {

// 8-point Gauss-Legendre on [-1, 1]: exact for polynomials of degree 15, so on
// pieces where the integrand turns by <= 0.2 rad its error is ~1e-20 relative.
constexpr std::array<double, 4> kGaussNodes = {0.1834346424956498, 0.5255324099163290,
                                               0.7966664774136267, 0.9602898564975363};
constexpr std::array<double, 4> kGaussWeights = {0.3626837833783620, 0.3137066458778873,
                                                 0.2223810344533745, 0.1012285362903763};

template <typename F>
double GaussLegendre(F f, double a, double b) {
  const double half = 0.5 * (b - a);
  const double mid = 0.5 * (a + b);
  double sum = 0.0;
  for (size_t i = 0; i < kGaussNodes.size(); ++i) {
    sum += kGaussWeights[i] * (f(mid - half * kGaussNodes[i]) + f(mid + half * kGaussNodes[i]));
  }
  return sum * half;
}

// ceil(v) as a count in [lo, hi]; NaN and infinities land on a bound, never in
// an out-of-range cast.
int CountIn(double v, int lo, int hi) {
  if (!(v > lo)) return lo;
  if (!(v < hi)) return hi;
  return static_cast<int>(std::ceil(v));
}

// How far a spiral piece may turn: keeps the Gauss-Legendre error negligible.
constexpr double kSpiralPieceTurnRad = 0.2;
// Table size cap per record: 8192 pieces keep 0.2 rad pieces up to 1600 rad of
// turning and 0.5 m knots up to 4 km, far beyond real records, while a hostile
// file of hundreds of records cannot make tables of gigabytes.
constexpr int kMaxTablePieces = 8192;

struct Spiral {
  double k0, rate;  // Curvature at ds = 0 and its derivative.
  double Heading(double hdg, double t) const { return hdg + k0 * t + 0.5 * rate * t * t; }
};

}  // namespace

GeometryEvaluator::GeometryEvaluator(const GeometryRecord& record) : record_(record) {
  const double length = std::max(0.0, record_.length);
  record_.length = length;
  curve_length_ = length;
  switch (record_.kind) {
    case GeometryKind::kLine: break;
    case GeometryKind::kArc: max_abs_curvature_ = std::abs(record_.curvature); break;
    case GeometryKind::kSpiral: {
      max_abs_curvature_ = std::max(std::abs(record_.curv_start), std::abs(record_.curv_end));
      // Knots of the integration: positions at every piece start, so that an
      // evaluation integrates one partial piece only.
      const int pieces = CountIn(max_abs_curvature_ * length / kSpiralPieceTurnRad, 1,
                                 kMaxTablePieces);
      const Spiral sp{record_.curv_start,
                      length > 0.0 ? (record_.curv_end - record_.curv_start) / length : 0.0};
      table_param_.resize(pieces + 1);
      table_arc_.resize(2 * (pieces + 1));  // Reused as (x, y) pairs for spirals.
      double x = 0.0, y = 0.0;
      for (int i = 0; i <= pieces; ++i) {
        const double t = length * i / pieces;
        if (i > 0) {
          const double t0 = table_param_[i - 1];
          x += GaussLegendre([&](double q) { return std::cos(sp.Heading(0.0, q)); }, t0, t);
          y += GaussLegendre([&](double q) { return std::sin(sp.Heading(0.0, q)); }, t0, t);
        }
        table_param_[i] = t;
        table_arc_[2 * i] = x;
        table_arc_[2 * i + 1] = y;
      }
      break;
    }
    case GeometryKind::kPoly3:
    case GeometryKind::kParamPoly3: {
      // poly3's u never exceeds its arc length, so u in [0, length] covers it.
      param_end_ = record_.kind == GeometryKind::kPoly3 || !record_.normalized ? length : 1.0;
      const int pieces = CountIn(length / 0.5, 16, kMaxTablePieces);
      table_param_.resize(pieces + 1);
      table_arc_.resize(pieces + 1);
      double arc = 0.0;
      double max_k = 0.0;
      for (int i = 0; i <= pieces; ++i) {
        const double p = param_end_ * i / pieces;
        if (i > 0) arc += ArcBetween(table_param_[i - 1], p);
        table_param_[i] = p;
        table_arc_[i] = arc;
        double u, v, du, dv;
        LocalAt(p, u, v, du, dv);
        // Second derivatives of the cubics.
        const bool poly3 = record_.kind == GeometryKind::kPoly3;
        const double ddu = poly3 ? 0.0 : 2 * record_.cu + 6 * record_.du * p;
        const double ddv = poly3 ? 2 * record_.c + 6 * record_.d * p
                                 : 2 * record_.cv + 6 * record_.dv * p;
        const double speed = std::hypot(du, dv);
        if (speed > 1e-9) max_k = std::max(max_k, std::abs(du * ddv - dv * ddu) / (speed * speed * speed));
      }
      // Knots are <= 0.5 m apart on curves that bend smoothly: a 25 % margin
      // covers the curvature peaking between two of them.
      max_abs_curvature_ = 1.25 * max_k;
      if (record_.kind == GeometryKind::kPoly3) {
        param_end_ = ParamAtArc(length);
      } else {
        curve_length_ = arc;
      }
      break;
    }
  }
}

void GeometryEvaluator::LocalAt(double p, double& u, double& v, double& du, double& dv) const {
  const GeometryRecord& r = record_;
  if (r.kind == GeometryKind::kPoly3) {
    u = p;
    du = 1.0;
    v = r.a + p * (r.b + p * (r.c + p * r.d));
    dv = r.b + p * (2 * r.c + p * 3 * r.d);
    return;
  }
  u = r.au + p * (r.bu + p * (r.cu + p * r.du));
  v = r.av + p * (r.bv + p * (r.cv + p * r.dv));
  du = r.bu + p * (2 * r.cu + p * 3 * r.du);
  dv = r.bv + p * (2 * r.cv + p * 3 * r.dv);
}

double GeometryEvaluator::Speed(double p) const {
  double u, v, du, dv;
  LocalAt(p, u, v, du, dv);
  return std::hypot(du, dv);
}

double GeometryEvaluator::ArcBetween(double p0, double p1) const {
  return GaussLegendre([this](double p) { return Speed(p); }, p0, p1);
}

double GeometryEvaluator::ParamAtArc(double arc) const {
  if (table_arc_.size() < 2) return 0.0;
  if (!(arc > 0.0)) return 0.0;
  if (arc >= table_arc_.back()) return table_param_.back();
  const size_t hi_knot = static_cast<size_t>(
      std::upper_bound(table_arc_.begin(), table_arc_.end(), arc) - table_arc_.begin());
  const size_t i = std::clamp<size_t>(hi_knot, 1, table_arc_.size() - 1) - 1;
  const double p_lo = table_param_[i], p_hi = table_param_[i + 1];
  const double arc_lo = table_arc_[i], arc_hi = table_arc_[i + 1];
  const double want = arc - arc_lo;
  // Bracketed Newton: arc(p) is monotone in p, so [lo, hi] always holds the
  // root; a step leaving it (a cusp, where the speed is ~0) bisects instead.
  double lo = p_lo, hi = p_hi;
  double p = arc_hi > arc_lo ? p_lo + (p_hi - p_lo) * want / (arc_hi - arc_lo) : p_lo;
  for (int iter = 0; iter < 30; ++iter) {
    const double f = ArcBetween(p_lo, p) - want;
    if (std::abs(f) < 1e-12) break;
    if (f > 0) hi = p; else lo = p;
    const double speed = Speed(p);
    double next = speed > 1e-12 ? p - f / speed : 0.5 * (lo + hi);
    if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
    if (hi - lo < 1e-15) break;
    p = next;
  }
  return p;
}

Pose GeometryEvaluator::At(double ds) const {
  const GeometryRecord& r = record_;
  const double length = r.length;
  ds = std::clamp(ds, 0.0, length);
  switch (r.kind) {
    case GeometryKind::kLine:
      return {r.x + ds * std::cos(r.hdg), r.y + ds * std::sin(r.hdg), r.hdg};
    case GeometryKind::kArc: {
      // Chord form: exact, and tends to the line as the curvature vanishes
      // (the textbook (sin(h + k s) - sin h) / k cancels catastrophically).
      const double turn = r.curvature * ds;
      const double half = 0.5 * turn;
      const double chord = std::abs(half) < 1e-8 ? ds : ds * std::sin(half) / half;
      return {r.x + chord * std::cos(r.hdg + half), r.y + chord * std::sin(r.hdg + half),
              r.hdg + turn};
    }
    case GeometryKind::kSpiral: {
      const Spiral sp{r.curv_start, length > 0.0 ? (r.curv_end - r.curv_start) / length : 0.0};
      const size_t pieces = table_param_.size() - 1;
      size_t i = 0;
      if (length > 0.0) {
        const double f = ds / length * static_cast<double>(pieces);
        i = f >= static_cast<double>(pieces) ? pieces : static_cast<size_t>(std::max(0.0, f));
      }
      const double t0 = table_param_[i];
      double lx = table_arc_[2 * i], ly = table_arc_[2 * i + 1];
      if (ds > t0) {
        lx += GaussLegendre([&](double q) { return std::cos(sp.Heading(0.0, q)); }, t0, ds);
        ly += GaussLegendre([&](double q) { return std::sin(sp.Heading(0.0, q)); }, t0, ds);
      }
      const double c = std::cos(r.hdg), s = std::sin(r.hdg);
      return {r.x + lx * c - ly * s, r.y + lx * s + ly * c, sp.Heading(r.hdg, ds)};
    }
    case GeometryKind::kPoly3:
    case GeometryKind::kParamPoly3: {
      double arc = ds;
      if (r.kind == GeometryKind::kParamPoly3) {
        arc = length > 0.0 ? ds / length * curve_length_ : 0.0;
      }
      const double p = ParamAtArc(arc);
      double u, v, du, dv;
      LocalAt(p, u, v, du, dv);
      double local_heading = std::atan2(dv, du);
      if (std::hypot(du, dv) < 1e-12) {
        // A cusp: the tangent is the direction of the second derivative.
        const double ddu = r.kind == GeometryKind::kPoly3 ? 0.0 : 2 * r.cu + 6 * r.du * p;
        const double ddv = r.kind == GeometryKind::kPoly3 ? 2 * r.c + 6 * r.d * p
                                                          : 2 * r.cv + 6 * r.dv * p;
        local_heading = std::atan2(ddv, ddu);
      }
      const double c = std::cos(r.hdg), s = std::sin(r.hdg);
      return {r.x + u * c - v * s, r.y + u * s + v * c, r.hdg + local_heading};
    }
  }
  return {r.x, r.y, r.hdg};
}

ReferenceLine::ReferenceLine(std::vector<GeometryRecord> records) {
  std::stable_sort(records.begin(), records.end(),
                   [](const GeometryRecord& a, const GeometryRecord& b) { return a.s < b.s; });
  pieces_.reserve(records.size());
  for (const GeometryRecord& r : records) pieces_.emplace_back(r);
}

size_t ReferenceLine::PieceAt(double s) const {
  size_t lo = 0, hi = pieces_.size();
  while (hi - lo > 1) {
    const size_t mid = (lo + hi) / 2;
    if (pieces_[mid].record().s <= s) lo = mid; else hi = mid;
  }
  return lo;
}

Pose ReferenceLine::At(double s) const {
  if (pieces_.empty()) return {};
  const GeometryEvaluator& piece = pieces_[PieceAt(s)];
  return piece.At(s - piece.record().s);
}

double ReferenceLine::end_s() const {
  if (pieces_.empty()) return 0.0;
  return pieces_.back().record().s + pieces_.back().record().length;
}

double ReferenceLine::MaxAbsCurvature(double s0, double s1) const {
  double k = 0.0;
  for (size_t i = 0; i < pieces_.size(); ++i) {
    const double start = pieces_[i].record().s;
    const double end = i + 1 < pieces_.size() ? pieces_[i + 1].record().s
                                              : start + pieces_[i].record().length;
    if (start <= s1 && end >= s0) k = std::max(k, pieces_[i].MaxAbsCurvature());
  }
  return k;
}

std::vector<double> ReferenceLine::RecordStarts() const {
  std::vector<double> out;
  out.reserve(pieces_.size());
  for (const GeometryEvaluator& p : pieces_) out.push_back(p.record().s);
  return out;
}

PiecewiseCubic::PiecewiseCubic(std::vector<CubicRecord> records) : records_(std::move(records)) {
  std::stable_sort(records_.begin(), records_.end(),
                   [](const CubicRecord& a, const CubicRecord& b) { return a.s < b.s; });
}

double PiecewiseCubic::At(double s) const {
  if (records_.empty()) return 0.0;
  // The last record starting at or before s.
  auto it = std::upper_bound(records_.begin(), records_.end(), s,
                             [](double v, const CubicRecord& r) { return v < r.s; });
  if (it == records_.begin()) return records_.front().a;
  const CubicRecord& r = *(it - 1);
  const double ds = s - r.s;
  return r.a + ds * (r.b + ds * (r.c + ds * r.d));
}

double PiecewiseCubic::MaxAbsFirstDerivative(double s0, double s1) const {
  double m = 0.0;
  for (size_t i = 0; i < records_.size(); ++i) {
    const CubicRecord& r = records_[i];
    const double end = i + 1 < records_.size() ? records_[i + 1].s : s1;
    if (r.s > s1 || end < s0) continue;
    // |b + 2c ds + 3d ds^2| <= |b| + 2|c| L + 3|d| L^2 for |ds| <= L.
    const double reach = std::max(std::abs(std::max(s0, r.s) - r.s),
                                  std::abs(std::min(s1, end) - r.s));
    m = std::max(m, std::abs(r.b) + 2 * std::abs(r.c) * reach + 3 * std::abs(r.d) * reach * reach);
  }
  return m;
}

double PiecewiseCubic::MaxAbsSecondDerivative(double s0, double s1) const {
  double m = 0.0;
  for (size_t i = 0; i < records_.size(); ++i) {
    const CubicRecord& r = records_[i];
    const double end = i + 1 < records_.size() ? records_[i + 1].s : s1;
    if (r.s > s1 || end < s0) continue;
    // f'' = 2c + 6d ds is linear: its extremes are at the ends of the overlap.
    const double lo = std::max(s0, r.s) - r.s;
    const double hi = std::max(lo, std::min(s1, end) - r.s);
    m = std::max({m, std::abs(2 * r.c + 6 * r.d * lo), std::abs(2 * r.c + 6 * r.d * hi)});
  }
  return m;
}

double ChordStep(double curvature, double max_chord, double max_step) {
  if (!(curvature > 1e-12)) return max_step;
  // The chord whose sagitta on a circle of radius r is max_chord.
  const double r = 1.0 / curvature;
  const double h = max_chord >= r ? r : 2.0 * std::sqrt(max_chord * (2.0 * r - max_chord));
  if (!(h > kMinSampleStepM)) return std::min(kMinSampleStepM, max_step);
  return std::min(h, max_step);
}

double HeadingChange(const Polyline& line) {
  double total = 0.0;
  bool have_previous = false;
  double previous = 0.0;
  for (size_t i = 1; i < line.size(); ++i) {
    const double dx = line[i].x - line[i - 1].x;
    const double dy = line[i].y - line[i - 1].y;
    if (std::hypot(dx, dy) < 1e-6) continue;
    const double heading = std::atan2(dy, dx);
    if (have_previous) {
      double d = heading - previous;
      while (d > std::numbers::pi) d -= 2.0 * std::numbers::pi;
      while (d < -std::numbers::pi) d += 2.0 * std::numbers::pi;
      total += d;
    }
    previous = heading;
    have_previous = true;
  }
  return total;
}

}  // namespace lanercnn::mapdb::opendrive
