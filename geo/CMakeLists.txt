# lanercnn_geo: a map's local metric frame and WGS84, both ways (GeographicLib
# only), shared by the map store's importers and exports and by the client.
lanercnn_add_library(lanercnn_geo ${CMAKE_CURRENT_SOURCE_DIR}
  DEPS absl::status absl::statusor
  PRIVATE_DEPS absl::str_format GeographicLib::GeographicLib)
