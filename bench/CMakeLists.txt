# One program per *_bench.cc. twin_bench (Eigen engine vs the libtorch twin)
# needs the trainer and is built only with -DLANERCNN_BUILD_TRAINER=ON.
# bf16_gemm_bench compares against oneDNN's matmul and is built only where
# oneDNN is installed (libdnnl-dev), so a fresh machine and CI need nothing.
file(GLOB _benches CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cc)
if(NOT TARGET lanercnn_train)
  list(FILTER _benches EXCLUDE REGEX "/twin_bench\\.cc$")
endif()
find_package(dnnl CONFIG QUIET)
if(NOT dnnl_FOUND)
  list(FILTER _benches EXCLUDE REGEX "/bf16_gemm_bench\\.cc$")
endif()
foreach(_b ${_benches})
  get_filename_component(_name ${_b} NAME_WE)
  add_executable(${_name} ${_b})
  target_include_directories(${_name} PRIVATE ${CMAKE_SOURCE_DIR})
  target_link_libraries(${_name} PRIVATE lanercnn_model lanercnn_mapdb benchmark::benchmark)
  target_compile_definitions(${_name} PRIVATE
    LANERCNN_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    LANERCNN_DEFAULT_DATA="${CMAKE_SOURCE_DIR}/../shared/data")
endforeach()
target_link_libraries(train_bench PRIVATE lanercnn_train_core)
# The engine benchmark reads recorded scenes (real_track_scenes.h).
target_link_libraries(engine_bench PRIVATE lanercnn_scenes)
if(TARGET twin_bench)
  target_link_libraries(twin_bench PRIVATE lanercnn_train)
endif()
if(TARGET bf16_gemm_bench)
  target_link_libraries(bf16_gemm_bench PRIVATE DNNL::dnnl)
endif()
