file(GLOB _benches CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cc)
foreach(_b ${_benches})
  get_filename_component(_name ${_b} NAME_WE)
  add_executable(${_name} ${_b})
  target_link_libraries(${_name} PRIVATE lanercnn_model lanercnn_mapdb benchmark::benchmark)
  target_compile_definitions(${_name} PRIVATE
    LANERCNN_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    LANERCNN_DEFAULT_DATA="${CMAKE_SOURCE_DIR}/../shared/data")
endforeach()
