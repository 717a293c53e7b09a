find_package(OpenMP REQUIRED)
lanercnn_add_library(lanercnn_model ${CMAKE_CURRENT_SOURCE_DIR}
  DEPS lanercnn_base lanercnn_input lanercnn_mapdb Eigen3::Eigen OpenMP::OpenMP_CXX absl::status absl::statusor
       absl::strings absl::str_format
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
