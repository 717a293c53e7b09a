// LocalFrame: a map's local metric frame tied to WGS84, converted both ways.
//
// Stored maps are in local metres: UTM minus an origin offset, or one of
// Autoware's Lanelet2 projectors (MGRS, LocalCartesian, TransverseMercator).
// A LocalFrame is the formula of one such frame, so that anything in a map's
// coordinates (lanes, a scene, forecasts) can be drawn on a WGS84 map, and
// WGS84 points brought into the frame.
//
// Promises:
//  - The formulas are the ones the importers use to make the frame
//    (GeographicLib's UTMUPS, LocalCartesian and TransverseMercatorExact), so a
//    point goes back to where it came from: ToWgs84(FromWgs84(p)) == p to well
//    under 1e-9 degrees wherever the projection is defined. UTM maps are
//    ingested with PROJ, whose UTM agrees with GeographicLib's to nanometres.
//  - A frame with no geodetic reference (kind kLocal) cannot be created: the
//    error says so, and callers keep local metres.
//  - Nothing throws: GeographicLib's errors become InvalidArgument naming the
//    point and the frame.
#ifndef LANERCNN_GEO_LOCAL_FRAME_H_
#define LANERCNN_GEO_LOCAL_FRAME_H_

#include <optional>
#include <string_view>

#include "absl/status/statusor.h"

namespace lanercnn::geo {

enum class FrameKind { kLocal, kUtm, kMgrs, kLocalCartesian, kTransverseMercator };

// The name the store and the docs use: "local", "utm", "mgrs",
// "local_cartesian", "transverse_mercator".
std::string_view FrameKindName(FrameKind kind);
// The kind of a name above; InvalidArgument naming an unknown one.
absl::StatusOr<FrameKind> ParseFrameKind(std::string_view name);

// What defines a frame (the API's MapFrame, the store's mapdb::MapFrame).
struct FrameSpec {
  FrameKind kind = FrameKind::kLocal;
  int utm_zone = 0;       // kUtm, kMgrs: 1..60.
  bool utm_north = true;  // kUtm, kMgrs.
  // kUtm, kMgrs, kTransverseMercator: subtracted from projected metres.
  double origin_x = 0.0;
  double origin_y = 0.0;
  // kLocalCartesian, kTransverseMercator: the origin (degrees).
  std::optional<double> origin_lat;
  std::optional<double> origin_lon;
  // kLocalCartesian: the tangent plane's height (metres), where every point
  // lies; 0 when unset.
  std::optional<double> origin_alt;
};

struct LatLon {
  double lat = 0.0;  // Degrees, WGS84.
  double lon = 0.0;
};

struct LocalPoint {
  double x = 0.0;  // Metres east in the frame.
  double y = 0.0;  // Metres north.
};

class LocalFrame {
 public:
  // InvalidArgument when the spec is incomplete (a UTM zone outside 1..60, a
  // missing origin) or has no geodetic reference (kLocal).
  static absl::StatusOr<LocalFrame> Create(const FrameSpec& spec);

  // The WGS84 point of local metres (kLocalCartesian: on the origin's height).
  absl::StatusOr<LatLon> ToWgs84(const LocalPoint& local) const;
  // Local metres of a WGS84 point. kUtm and kMgrs project every point in the
  // frame's own zone and hemisphere, so a map that crosses a zone boundary
  // stays continuous.
  absl::StatusOr<LocalPoint> FromWgs84(const LatLon& point) const;

  const FrameSpec& spec() const { return spec_; }

 private:
  explicit LocalFrame(const FrameSpec& spec) : spec_(spec) {}
  FrameSpec spec_;
};

}  // namespace lanercnn::geo

#endif  // LANERCNN_GEO_LOCAL_FRAME_H_
