lanercnn_add_library(lanercnn_mapdb ${CMAKE_CURRENT_SOURCE_DIR}
  DEPS absl::status absl::statusor absl::strings absl::str_format Boost::headers SQLite::SQLite3 OpenSSL::Crypto
  PRIVATE_DEPS lanercnn_base lanercnn_geo pugixml::pugixml nlohmann_json::nlohmann_json PROJ::proj ZLIB::ZLIB
    GeographicLib::GeographicLib yaml-cpp)

add_executable(lanercnn-map ${CMAKE_CURRENT_SOURCE_DIR}/tools/map_cli.cc)
target_link_libraries(lanercnn-map PRIVATE lanercnn_mapdb lanercnn_base CLI11::CLI11 nlohmann_json::nlohmann_json spdlog::spdlog)
