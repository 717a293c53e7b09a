// GeographicLib projectors for Lanelet2 maps (see geo_projector.h). Each
// projector is the one Autoware's lanelet2_extension uses for the same
// projector_type, so a map ingested here and an Autoware vehicle's logs share
// one local frame.
#include "geo_projector.h"

#include <GeographicLib/Constants.hpp>
#include <GeographicLib/MGRS.hpp>
#include <GeographicLib/TransverseMercatorExact.hpp>
#include <GeographicLib/UTMUPS.hpp>

#include <cmath>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/str_format.h"

namespace lanercnn::mapdb::geo {
namespace {

absl::Status CheckOrigin(std::optional<double> lat, std::optional<double> lon,
                         std::optional<double> altitude, Projector p) {
  if (!lat.has_value() || !lon.has_value()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "origin: projector %s needs an origin (latitude and longitude)", ProjectorName(p)));
  }
  if (!std::isfinite(*lat) || !std::isfinite(*lon) || std::abs(*lat) > 90.0 ||
      std::abs(*lon) > 180.0) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "origin: lat %g lon %g is not a valid geodetic point", *lat, *lon));
  }
  if (altitude.has_value() && !(std::isfinite(*altitude) && std::abs(*altitude) <= 1e5)) {
    return absl::InvalidArgumentError(
        absl::StrFormat("origin altitude: %g is not a height in [-100000, 100000] m", *altitude));
  }
  return absl::OkStatus();
}

}  // namespace

bool IsGeoFrameKind(std::string_view kind) {
  return kind == "mgrs" || kind == "local_cartesian" || kind == "transverse_mercator";
}

absl::StatusOr<MapFrame> MakeGeoFrame(Projector p, std::optional<double> lat,
                                      std::optional<double> lon, std::optional<double> altitude,
                                      std::string_view mgrs_grid) {
  MapFrame f;
  f.kind = std::string(ProjectorName(p));
  switch (p) {
    case Projector::kUtm:
      return absl::InternalError("MakeGeoFrame: UTM frames are made with PROJ (lanelet2_utm.h)");
    case Projector::kMgrs: {
      if (mgrs_grid.empty()) {
        return absl::InvalidArgumentError(
            "mgrs_grid: projector mgrs needs the MGRS 100 km square, e.g. 54SUE");
      }
      std::string grid(mgrs_grid);
      absl::AsciiStrToUpper(&grid);
      int zone = 0;
      int prec = 0;
      bool north = true;
      double x = 0.0;
      double y = 0.0;
      try {
        // centerp = false: the square's south-west corner, which Autoware's
        // fmod(utm, 100 km) subtracts.
        GeographicLib::MGRS::Reverse(grid, zone, north, x, y, prec, false);
      } catch (const GeographicLib::GeographicErr& e) {
        return absl::InvalidArgumentError(
            absl::StrFormat("mgrs_grid: '%s' is not an MGRS grid square: %s", mgrs_grid, e.what()));
      }
      if (prec != 0) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "mgrs_grid: '%s' is not a 100 km square (zone, band and two letters, e.g. 54SUE)",
            mgrs_grid));
      }
      if (zone == 0) {
        // Polar squares are UPS; Autoware's MGRS projector is UTM only.
        return absl::InvalidArgumentError(
            absl::StrFormat("mgrs_grid: '%s' is a polar (UPS) square, which is not supported",
                            mgrs_grid));
      }
      f.mgrs_grid = grid;
      f.utm_zone = zone;
      f.utm_north = north;
      f.origin_x = x;
      f.origin_y = y;
      double corner_lat = 0.0;
      double corner_lon = 0.0;
      try {
        GeographicLib::UTMUPS::Reverse(zone, north, x, y, corner_lat, corner_lon);
      } catch (const GeographicLib::GeographicErr& e) {
        return absl::InvalidArgumentError(
            absl::StrFormat("mgrs_grid: '%s': corner not invertible: %s", mgrs_grid, e.what()));
      }
      f.origin_lat = corner_lat;
      f.origin_lon = corner_lon;
      f.proj_definition = absl::StrFormat("+proj=utm +zone=%d%s +datum=WGS84 +units=m +no_defs",
                                          zone, north ? "" : " +south");
      f.description = absl::StrFormat(
          "MGRS grid %s (Autoware MGRS): UTM zone %d%s (WGS84) minus the square's south-west "
          "corner, easting %.0f, northing %.0f",
          grid, zone, north ? "N" : "S", x, y);
      return f;
    }
    case Projector::kLocalCartesian: {
      if (auto s = CheckOrigin(lat, lon, altitude, p); !s.ok()) return s;
      f.origin_lat = *lat;
      f.origin_lon = *lon;
      f.origin_alt = altitude.value_or(0.0);
      f.description = absl::StrFormat(
          "LocalCartesian (Autoware LocalCartesian, GeographicLib): east, north of the tangent "
          "plane at lat %.9g, lon %.9g, height %.3f m (WGS84)",
          *lat, *lon, *f.origin_alt);
      return f;
    }
    case Projector::kTransverseMercator: {
      if (auto s = CheckOrigin(lat, lon, altitude, p); !s.ok()) return s;
      f.origin_lat = *lat;
      f.origin_lon = *lon;
      double x = 0.0;
      double y = 0.0;
      try {
        GeographicLib::TransverseMercatorExact::UTM().Forward(*lon, *lat, *lon, x, y);
      } catch (const GeographicLib::GeographicErr& e) {
        return absl::InvalidArgumentError(absl::StrFormat("origin: %s", e.what()));
      }
      f.origin_x = x;
      f.origin_y = y;
      f.proj_definition = absl::StrFormat(
          "+proj=tmerc +lat_0=0 +lon_0=%.12g +k=0.9996 +x_0=0 +y_0=0 +datum=WGS84 +units=m "
          "+no_defs",
          *lon);
      f.description = absl::StrFormat(
          "TransverseMercator (Autoware TransverseMercator, GeographicLib exact, k0 0.9996) on "
          "meridian %.9g minus the origin lat %.9g, lon %.9g",
          *lon, *lat, *lon);
      return f;
    }
  }
  return absl::InternalError("MakeGeoFrame: unknown projector");
}

absl::StatusOr<std::string> MgrsGridOf(double lat_deg, double lon_deg) {
  try {
    int zone = 0;
    bool north = true;
    double x = 0.0;
    double y = 0.0;
    GeographicLib::UTMUPS::Forward(lat_deg, lon_deg, zone, north, x, y);
    if (zone == 0) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "lat %.9g lon %.9g is in a polar (UPS) area, which MGRS maps do not support", lat_deg,
          lon_deg));
    }
    std::string grid;
    GeographicLib::MGRS::Forward(zone, north, x, y, lat_deg, 0, grid);
    return grid;
  } catch (const GeographicLib::GeographicErr& e) {
    return absl::InvalidArgumentError(
        absl::StrFormat("no MGRS square for lat %.9g lon %.9g: %s", lat_deg, lon_deg, e.what()));
  }
}

absl::StatusOr<GeoProjector> GeoProjector::Create(const MapFrame& frame) {
  if (!IsGeoFrameKind(frame.kind)) {
    return absl::InvalidArgumentError(
        absl::StrFormat("frame kind '%s' is not a GeographicLib projector", frame.kind));
  }
  auto kind = lanercnn::geo::ParseFrameKind(frame.kind);
  if (!kind.ok()) return kind.status();
  lanercnn::geo::FrameSpec spec;
  spec.kind = *kind;
  spec.utm_zone = frame.utm_zone;
  spec.utm_north = frame.utm_north;
  spec.origin_x = frame.origin_x;
  spec.origin_y = frame.origin_y;
  spec.origin_lat = frame.origin_lat;
  spec.origin_lon = frame.origin_lon;
  spec.origin_alt = frame.origin_alt;
  auto local = lanercnn::geo::LocalFrame::Create(spec);
  if (!local.ok()) return local.status();
  return GeoProjector(std::move(*local));
}

absl::StatusOr<Point2> GeoProjector::Forward(double lat_deg, double lon_deg) const {
  auto p = frame_.FromWgs84({lat_deg, lon_deg});
  if (!p.ok()) return p.status();
  return Point2{p->x, p->y};
}

absl::StatusOr<LatLon> GeoProjector::Inverse(const Point2& local) const {
  auto ll = frame_.ToWgs84({local.x, local.y});
  if (!ll.ok()) return ll.status();
  return LatLon{ll->lat, ll->lon};
}

}  // namespace lanercnn::mapdb::geo
