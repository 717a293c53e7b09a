# The libtorch trainer (built only with -DLANERCNN_BUILD_TRAINER=ON): the
# libtorch twin of the network, labels, losses, the sample cache, validation,
# checkpoints and the `lanercnn-train` CLI. docs/training.md describes it.
lanercnn_add_library(lanercnn_train ${CMAKE_CURRENT_SOURCE_DIR}
  DEPS lanercnn_model lanercnn_scenes lanercnn_mapdb ${TORCH_LIBRARIES} absl::status
       absl::statusor absl::strings absl::str_format
  PRIVATE_DEPS nlohmann_json::nlohmann_json ZLIB::ZLIB)
target_compile_definitions(lanercnn_train PRIVATE LANERCNN_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

add_executable(lanercnn-train ${CMAKE_CURRENT_SOURCE_DIR}/tools/train_cli.cc)
target_link_libraries(lanercnn-train PRIVATE lanercnn_train CLI11::CLI11 nlohmann_json::nlohmann_json)
