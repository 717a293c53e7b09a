lanercnn_add_library(lanercnn_eval ${CMAKE_CURRENT_SOURCE_DIR}
  DEPS lanercnn_input lanercnn_model lanercnn_scenes lanercnn_mapdb absl::status absl::statusor absl::strings absl::str_format
  PRIVATE_DEPS nlohmann_json::nlohmann_json)

add_executable(lanercnn-eval ${CMAKE_CURRENT_SOURCE_DIR}/tools/eval_cli.cc)
# The tool is part of the module: it reads the module's internal headers (src/).
target_include_directories(lanercnn-eval PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(lanercnn-eval PRIVATE lanercnn_eval lanercnn_base CLI11::CLI11 nlohmann_json::nlohmann_json)
