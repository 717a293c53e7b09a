// PROJ-backed UTM projection used by the Lanelet2 importer (see lanelet2_utm.h).
#include "lanelet2_utm.h"

#include <proj.h>

#include <cmath>
#include <utility>

#include "absl/strings/str_format.h"

namespace lanercnn::mapdb::lanelet2 {

int UtmZoneOfLongitude(double lon_deg) {
  // Longitude 180 belongs to zone 60, not a zone 61.
  int zone = static_cast<int>(std::floor((lon_deg + 180.0) / 6.0)) + 1;
  if (zone > 60) zone = 60;
  if (zone < 1) zone = 1;
  return zone;
}

struct UtmProjector::State {
  PJ_CONTEXT* context = nullptr;
  PJ* projection = nullptr;
  ~State() {
    if (projection != nullptr) proj_destroy(projection);
    if (context != nullptr) proj_context_destroy(context);
  }
};

UtmProjector::UtmProjector(std::unique_ptr<State> state, std::string definition)
    : state_(std::move(state)), definition_(std::move(definition)) {}
UtmProjector::UtmProjector(UtmProjector&&) noexcept = default;
UtmProjector& UtmProjector::operator=(UtmProjector&&) noexcept = default;
UtmProjector::~UtmProjector() = default;

absl::StatusOr<UtmProjector> UtmProjector::Create(int zone, bool north) {
  if (zone < 1 || zone > 60) {
    return absl::InvalidArgumentError(absl::StrFormat("UTM zone %d is outside 1..60", zone));
  }
  std::string definition = absl::StrFormat("+proj=utm +zone=%d%s +datum=WGS84 +units=m +no_defs",
                                           zone, north ? "" : " +south");
  auto state = std::make_unique<State>();
  state->context = proj_context_create();
  if (state->context == nullptr) return absl::InternalError("PROJ: cannot create a context");
  // The projection is used as a bare conversion (radians lon/lat in, metres
  // out), which fixes the axis order and needs no proj.db lookup.
  proj_log_level(state->context, PJ_LOG_NONE);
  state->projection = proj_create(state->context, definition.c_str());
  if (state->projection == nullptr) {
    const int err = proj_context_errno(state->context);
    return absl::InternalError(absl::StrFormat("PROJ: cannot create '%s': %s", definition,
                                               proj_context_errno_string(state->context, err)));
  }
  return UtmProjector(std::move(state), std::move(definition));
}

absl::StatusOr<Point2> UtmProjector::Forward(double lat_deg, double lon_deg) const {
  PJ_COORD in = proj_coord(proj_torad(lon_deg), proj_torad(lat_deg), 0.0, 0.0);
  PJ_COORD out = proj_trans(state_->projection, PJ_FWD, in);
  if (!std::isfinite(out.xy.x) || !std::isfinite(out.xy.y) || out.xy.x == HUGE_VAL) {
    const int err = proj_errno(state_->projection);
    proj_errno_reset(state_->projection);
    return absl::InvalidArgumentError(
        absl::StrFormat("cannot project lat %.9g lon %.9g to %s: %s", lat_deg, lon_deg,
                        definition_, proj_context_errno_string(state_->context, err)));
  }
  return Point2{out.xy.x, out.xy.y};
}

absl::StatusOr<LatLon> UtmProjector::Inverse(double easting, double northing) const {
  PJ_COORD in = proj_coord(easting, northing, 0.0, 0.0);
  PJ_COORD out = proj_trans(state_->projection, PJ_INV, in);
  if (!std::isfinite(out.lp.lam) || !std::isfinite(out.lp.phi) || out.lp.lam == HUGE_VAL) {
    const int err = proj_errno(state_->projection);
    proj_errno_reset(state_->projection);
    return absl::InvalidArgumentError(
        absl::StrFormat("cannot invert easting %.10g northing %.10g from %s: %s", easting, northing,
                        definition_, proj_context_errno_string(state_->context, err)));
  }
  return LatLon{proj_todeg(out.lp.phi), proj_todeg(out.lp.lam)};
}

}  // namespace lanercnn::mapdb::lanelet2
