# lanercnn_base: the small concepts every module shares (text, bounded gunzip,
# numbers, config fields); depends on abseil, zlib and the header-only
# nlohmann JSON only, so every module and the client may link it.
lanercnn_add_library(lanercnn_base ${CMAKE_CURRENT_SOURCE_DIR}
  DEPS absl::status absl::statusor absl::strings absl::str_format nlohmann_json::nlohmann_json
  PRIVATE_DEPS ZLIB::ZLIB)
