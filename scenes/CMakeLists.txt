lanercnn_add_library(lanercnn_scenes ${CMAKE_CURRENT_SOURCE_DIR}
  DEPS lanercnn_mapdb absl::status absl::statusor absl::strings absl::str_format
  PRIVATE_DEPS pugixml::pugixml nlohmann_json::nlohmann_json ZLIB::ZLIB)
target_compile_definitions(lanercnn_scenes PRIVATE LANERCNN_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
