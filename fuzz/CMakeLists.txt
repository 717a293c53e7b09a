# libFuzzer targets, built with clang in the sanitizer tree
# (scripts/build-sanitized.sh); scripts/fuzz.sh builds them, seeds the corpora
# and runs each target for a bounded time.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "LANERCNN_BUILD_FUZZERS needs clang (libFuzzer)")
endif()

# `fuzzers` builds every target below.
add_custom_target(fuzzers)
function(lanercnn_add_fuzzer name source)
  add_executable(${name} ${source})
  add_dependencies(fuzzers ${name})
  target_link_libraries(${name} PRIVATE ${ARGN})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endfunction()

foreach(_format lanelet2_osm:1 commonroad_xml:2 argoverse2_json:3 argoverse1_csv:4 opendrive:5)
  string(REPLACE ":" ";" _pair ${_format})
  list(GET _pair 0 _name)
  list(GET _pair 1 _value)
  lanercnn_add_fuzzer(fuzz_map_${_name} fuzz_map_importers.cc lanercnn_mapdb)
  target_compile_definitions(fuzz_map_${_name} PRIVATE LANERCNN_FUZZ_MAP_FORMAT=${_value})
endforeach()

foreach(_reader interaction:0 commonroad:1 argoverse1:2 argoverse2:3 argoverse2_sensor:4 scene_json:5)
  string(REPLACE ":" ";" _pair ${_reader})
  list(GET _pair 0 _name)
  list(GET _pair 1 _value)
  lanercnn_add_fuzzer(fuzz_scenes_${_name} fuzz_scene_readers.cc lanercnn_scenes)
  target_compile_definitions(fuzz_scenes_${_name} PRIVATE LANERCNN_FUZZ_READER=${_value})
endforeach()

lanercnn_add_fuzzer(fuzz_safetensors fuzz_safetensors.cc lanercnn_model)

lanercnn_add_fuzzer(fuzz_predict_request fuzz_predict_request.cc lanercnn_server)
# The server's validation and scene building are its internals (server/src).
target_include_directories(fuzz_predict_request PRIVATE ${PROJECT_SOURCE_DIR}/server/src)
target_compile_definitions(fuzz_predict_request PRIVATE
                           LANERCNN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
