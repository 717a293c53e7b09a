lanercnn_add_library(lanercnn_eval ${CMAKE_CURRENT_SOURCE_DIR}
  DEPS lanercnn_scenes lanercnn_mapdb absl::status absl::statusor absl::strings absl::str_format
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
