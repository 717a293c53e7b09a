lanercnn_add_library(lanercnn_scenes ${CMAKE_CURRENT_SOURCE_DIR}
  DEPS lanercnn_input lanercnn_mapdb absl::status absl::statusor absl::strings absl::str_format
  PRIVATE_DEPS lanercnn_base pugixml::pugixml nlohmann_json::nlohmann_json ZLIB::ZLIB)
include(${CMAKE_CURRENT_SOURCE_DIR}/builtin_splits.cmake)
lanercnn_write_builtin_splits(${CMAKE_CURRENT_BINARY_DIR}/builtin_splits.cc)
target_sources(lanercnn_scenes PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/builtin_splits.cc)
