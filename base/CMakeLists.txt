# lanercnn_base: the small concepts every module shares (text, bounded gunzip);
# depends on abseil and zlib only, so every module and the client may link it.
lanercnn_add_library(lanercnn_base ${CMAKE_CURRENT_SOURCE_DIR}
  DEPS absl::status absl::strings absl::str_format
  PRIVATE_DEPS ZLIB::ZLIB)
