#include "lanercnn/geo/local_frame.h"

#include <GeographicLib/LocalCartesian.hpp>
#include <GeographicLib/TransverseMercatorExact.hpp>
#include <GeographicLib/UTMUPS.hpp>

#include <cmath>

#include "absl/strings/str_format.h"

namespace lanercnn::geo {
namespace {

bool IsUtmBased(FrameKind kind) { return kind == FrameKind::kUtm || kind == FrameKind::kMgrs; }

bool ValidOrigin(const FrameSpec& spec) {
  return spec.origin_lat.has_value() && spec.origin_lon.has_value() &&
         std::isfinite(*spec.origin_lat) && std::isfinite(*spec.origin_lon) &&
         std::abs(*spec.origin_lat) <= 90.0 && std::abs(*spec.origin_lon) <= 180.0;
}

}  // namespace

std::string_view FrameKindName(FrameKind kind) {
  switch (kind) {
    case FrameKind::kLocal: return "local";
    case FrameKind::kUtm: return "utm";
    case FrameKind::kMgrs: return "mgrs";
    case FrameKind::kLocalCartesian: return "local_cartesian";
    case FrameKind::kTransverseMercator: return "transverse_mercator";
  }
  return "local";
}

absl::StatusOr<FrameKind> ParseFrameKind(std::string_view name) {
  for (FrameKind k : {FrameKind::kLocal, FrameKind::kUtm, FrameKind::kMgrs,
                      FrameKind::kLocalCartesian, FrameKind::kTransverseMercator}) {
    if (FrameKindName(k) == name) return k;
  }
  return absl::InvalidArgumentError(absl::StrFormat(
      "frame kind '%s' is not one of local, utm, mgrs, local_cartesian, transverse_mercator",
      name));
}

absl::StatusOr<LocalFrame> LocalFrame::Create(const FrameSpec& spec) {
  const std::string_view name = FrameKindName(spec.kind);
  if (spec.kind == FrameKind::kLocal) {
    return absl::InvalidArgumentError(
        "frame local has no geodetic reference: its coordinates stay local metres");
  }
  if (IsUtmBased(spec.kind) && (spec.utm_zone < 1 || spec.utm_zone > 60)) {
    return absl::InvalidArgumentError(
        absl::StrFormat("frame %s has UTM zone %d, not 1..60", name, spec.utm_zone));
  }
  if (!IsUtmBased(spec.kind) && !ValidOrigin(spec)) {
    return absl::InvalidArgumentError(
        absl::StrFormat("frame %s needs an origin latitude and longitude", name));
  }
  if (!std::isfinite(spec.origin_x) || !std::isfinite(spec.origin_y) ||
      (spec.origin_alt.has_value() && !std::isfinite(*spec.origin_alt))) {
    return absl::InvalidArgumentError(absl::StrFormat("frame %s has a non-finite origin", name));
  }
  return LocalFrame(spec);
}

absl::StatusOr<LatLon> LocalFrame::ToWgs84(const LocalPoint& local) const {
  const std::string_view name = FrameKindName(spec_.kind);
  if (!std::isfinite(local.x) || !std::isfinite(local.y)) {
    return absl::InvalidArgumentError(
        absl::StrFormat("cannot invert x %g y %g from %s: not finite", local.x, local.y, name));
  }
  double lat = 0.0;
  double lon = 0.0;
  try {
    if (IsUtmBased(spec_.kind)) {
      GeographicLib::UTMUPS::Reverse(spec_.utm_zone, spec_.utm_north, local.x + spec_.origin_x,
                                     local.y + spec_.origin_y, lat, lon);
    } else if (spec_.kind == FrameKind::kLocalCartesian) {
      // The forward projection dropped z; find the z at which (x, y, z) lies
      // at the origin's height, where every point was projected. z is
      // -d^2 / 2R to first order and the fixed point gains a factor ~d/R a step.
      const double h0 = spec_.origin_alt.value_or(0.0);
      const GeographicLib::LocalCartesian lc(*spec_.origin_lat, *spec_.origin_lon, h0);
      double z = 0.0;
      double h = 0.0;
      for (int i = 0; i < 8; ++i) {
        lc.Reverse(local.x, local.y, z, lat, lon, h);
        if (std::abs(h - h0) < 1e-9) break;
        double x = 0.0;
        double y = 0.0;
        lc.Forward(lat, lon, h0, x, y, z);
      }
    } else {
      GeographicLib::TransverseMercatorExact::UTM().Reverse(
          *spec_.origin_lon, local.x + spec_.origin_x, local.y + spec_.origin_y, lat, lon);
    }
  } catch (const GeographicLib::GeographicErr& e) {
    return absl::InvalidArgumentError(absl::StrFormat("cannot invert x %.10g y %.10g from %s: %s",
                                                      local.x, local.y, name, e.what()));
  }
  if (!std::isfinite(lat) || !std::isfinite(lon)) {
    return absl::InvalidArgumentError(
        absl::StrFormat("cannot invert x %.10g y %.10g from %s", local.x, local.y, name));
  }
  return LatLon{lat, lon};
}

absl::StatusOr<LocalPoint> LocalFrame::FromWgs84(const LatLon& point) const {
  const std::string_view name = FrameKindName(spec_.kind);
  if (!std::isfinite(point.lat) || !std::isfinite(point.lon) || std::abs(point.lat) > 90.0 ||
      std::abs(point.lon) > 180.0) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "cannot project lat %.9g lon %.9g with %s: not a geodetic point", point.lat, point.lon,
        name));
  }
  try {
    if (IsUtmBased(spec_.kind)) {
      int zone = 0;
      bool north = true;
      double x = 0.0;
      double y = 0.0;
      GeographicLib::UTMUPS::Forward(point.lat, point.lon, zone, north, x, y, spec_.utm_zone);
      if (north != spec_.utm_north) {
        GeographicLib::UTMUPS::Transfer(zone, north, x, y, spec_.utm_zone, spec_.utm_north, x, y,
                                        zone);
      }
      return LocalPoint{x - spec_.origin_x, y - spec_.origin_y};
    }
    if (spec_.kind == FrameKind::kLocalCartesian) {
      const double h0 = spec_.origin_alt.value_or(0.0);
      const GeographicLib::LocalCartesian lc(*spec_.origin_lat, *spec_.origin_lon, h0);
      double x = 0.0;
      double y = 0.0;
      double z = 0.0;
      lc.Forward(point.lat, point.lon, h0, x, y, z);
      return LocalPoint{x, y};
    }
    double x = 0.0;
    double y = 0.0;
    GeographicLib::TransverseMercatorExact::UTM().Forward(*spec_.origin_lon, point.lat, point.lon,
                                                          x, y);
    return LocalPoint{x - spec_.origin_x, y - spec_.origin_y};
  } catch (const GeographicLib::GeographicErr& e) {
    return absl::InvalidArgumentError(absl::StrFormat("cannot project lat %.9g lon %.9g with %s: %s",
                                                      point.lat, point.lon, name, e.what()));
  }
}

}  // namespace lanercnn::geo
