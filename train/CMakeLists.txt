# lanercnn_train_core: training on the engine's own kernels — labels, samples
# and their cache, configs, the objective's arithmetic (loss.h), the native
# backend, the training loop and validation — built always, with the
# `lanercnn-train` CLI, so its tests run in CI.
# lanercnn_train: the libtorch twin as a second backend (the parity oracle),
# built only with -DLANERCNN_BUILD_TRAINER=ON. docs/training.md describes both.
find_package(OpenMP REQUIRED)
set(_train_dir ${CMAKE_CURRENT_SOURCE_DIR})
add_library(lanercnn_train_core STATIC
  ${_train_dir}/src/dataset.cc
  ${_train_dir}/src/epoch_order.cc
  ${_train_dir}/src/initial_weights.cc
  ${_train_dir}/src/labels.cc
  ${_train_dir}/src/loss.cc
  ${_train_dir}/src/native_adam.cc
  ${_train_dir}/src/native_backend.cc
  ${_train_dir}/src/native_step.cc
  ${_train_dir}/src/sample.cc
  ${_train_dir}/src/sample_cache.cc
  ${_train_dir}/src/train_config.cc
  ${_train_dir}/src/trainer.cc
  ${_train_dir}/src/trainer_state.cc
  ${_train_dir}/src/validation.cc)
target_include_directories(lanercnn_train_core PUBLIC ${_train_dir}/include PRIVATE ${_train_dir}/src)
target_link_libraries(lanercnn_train_core
  PUBLIC lanercnn_base lanercnn_input lanercnn_model lanercnn_scenes lanercnn_mapdb lanercnn_eval absl::status absl::statusor absl::strings
         absl::str_format lanercnn_options
  PRIVATE nlohmann_json::nlohmann_json ZLIB::ZLIB OpenMP::OpenMP_CXX)

add_executable(lanercnn-train ${_train_dir}/tools/train_cli.cc)
target_include_directories(lanercnn-train PRIVATE ${_train_dir}/src)
target_link_libraries(lanercnn-train PRIVATE lanercnn_train_core CLI11::CLI11
                      nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX)

if(LANERCNN_BUILD_TRAINER)
  add_library(lanercnn_train STATIC
    ${_train_dir}/src/adam.cc
    ${_train_dir}/src/checkpoint.cc
    ${_train_dir}/src/objective.cc
    ${_train_dir}/src/scene_tensors.cc
    ${_train_dir}/src/torch_backend.cc
    ${_train_dir}/src/torch_network.cc)
  target_include_directories(lanercnn_train PUBLIC ${_train_dir}/include PRIVATE ${_train_dir}/src)
  target_link_libraries(lanercnn_train PUBLIC lanercnn_train_core ${TORCH_LIBRARIES}
                        PRIVATE nlohmann_json::nlohmann_json ZLIB::ZLIB)
  # The CLI offers backend "torch" too.
  target_link_libraries(lanercnn-train PRIVATE lanercnn_train)
  target_compile_definitions(lanercnn-train PRIVATE LANERCNN_HAVE_TORCH_BACKEND)
endif()
