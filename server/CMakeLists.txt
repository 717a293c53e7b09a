# lanercnn_server: the gRPC services and everything behind them (no main);
# lanercnn-server: the binary. See docs/server.md.
find_package(OpenMP REQUIRED)
lanercnn_add_library(lanercnn_server ${CMAKE_CURRENT_SOURCE_DIR}
  DEPS lanercnn_base lanercnn_input lanercnn_model lanercnn_mapdb lanercnn_proto gRPC::grpc++ absl::status absl::statusor
       absl::strings absl::str_format OpenMP::OpenMP_CXX
  PRIVATE_DEPS gRPC::grpc++_reflection spdlog::spdlog nlohmann_json::nlohmann_json CLI11::CLI11
               Boost::headers ZLIB::ZLIB)

# The build's git description for ServerStatus.server_version (empty outside git).
execute_process(COMMAND git describe --always --dirty
                WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}
                OUTPUT_VARIABLE _lanercnn_git OUTPUT_STRIP_TRAILING_WHITESPACE
                ERROR_QUIET)
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/server_core.cc PROPERTIES
  COMPILE_DEFINITIONS "LANERCNN_GIT_DESCRIBE=\"${_lanercnn_git}\"")

add_executable(lanercnn-server ${CMAKE_CURRENT_SOURCE_DIR}/tools/server_main.cc)
target_include_directories(lanercnn-server PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(lanercnn-server PRIVATE lanercnn_server)

# Seeded random weights for demos and load tests before trained weights exist.
add_executable(lanercnn-random-weights ${CMAKE_CURRENT_SOURCE_DIR}/tools/random_weights_main.cc)
target_link_libraries(lanercnn-random-weights PRIVATE lanercnn_model)
