# Every tests/<module>/*_test.cc is its own GoogleTest executable, registered
# with ctest. Tests find their fixtures through LANERCNN_SOURCE_DIR and the real
# data through $LANERCNN_DATA (default ../shared/data beside the checkout).
set(LANERCNN_DEFAULT_DATA "${CMAKE_SOURCE_DIR}/../shared/data")

# The helpers every suite shares (fixture and data paths, temp dirs), built once.
add_library(lanercnn_test_support STATIC ${CMAKE_CURRENT_SOURCE_DIR}/test_support.cc)
target_include_directories(lanercnn_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(lanercnn_test_support PUBLIC GTest::gtest lanercnn_options)
target_compile_definitions(lanercnn_test_support PRIVATE
  LANERCNN_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  LANERCNN_DEFAULT_DATA="${LANERCNN_DEFAULT_DATA}")

function(lanercnn_add_tests module)
  cmake_parse_arguments(ARG "" "" "DEPS" ${ARGN})
  file(GLOB _tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*_test.cc)
  foreach(_t ${_tests})
    get_filename_component(_name ${_t} NAME_WE)
    set(_target ${module}_${_name})
    add_executable(${_target} ${_t})
    target_link_libraries(${_target} PRIVATE ${ARG_DEPS} lanercnn_test_support GTest::gtest
                          GTest::gmock GTest::gtest_main)
    target_compile_definitions(${_target} PRIVATE
      LANERCNN_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
      LANERCNN_DEFAULT_DATA="${LANERCNN_DEFAULT_DATA}"
      LANERCNN_MAP_CLI="$<TARGET_FILE:lanercnn-map>")
    add_dependencies(${_target} lanercnn-map)
    gtest_discover_tests(${_target} DISCOVERY_TIMEOUT 60
      PROPERTIES LABELS ${module} ENVIRONMENT "ASAN_OPTIONS=detect_leaks=1")
  endforeach()
endfunction()

lanercnn_add_tests(base DEPS lanercnn_base)
lanercnn_add_tests(mapdb DEPS lanercnn_mapdb nlohmann_json::nlohmann_json)
foreach(_module scenes model eval)
  if(TARGET lanercnn_${_module})
    lanercnn_add_tests(${_module} DEPS lanercnn_${_module} nlohmann_json::nlohmann_json)
  endif()
endforeach()
lanercnn_add_tests(train DEPS lanercnn_train_core nlohmann_json::nlohmann_json)
if(TARGET lanercnn_train)
  # The libtorch trainer and its parity with the engine (-DLANERCNN_BUILD_TRAINER=ON).
  lanercnn_add_tests(train_torch DEPS lanercnn_train nlohmann_json::nlohmann_json)
endif()
if(TARGET lanercnn_proto)
  lanercnn_add_tests(proto DEPS lanercnn_proto)
endif()
if(TARGET lanercnn_server)
  lanercnn_add_tests(server DEPS lanercnn_server nlohmann_json::nlohmann_json)
endif()
if(TARGET lanercnn_client)
  lanercnn_add_tests(client DEPS lanercnn_client nlohmann_json::nlohmann_json)
endif()
if(TARGET lanercnn_server AND TARGET lanercnn_client)
  lanercnn_add_tests(e2e DEPS lanercnn_server lanercnn_client nlohmann_json::nlohmann_json)
  # The end-to-end tests also run the real binaries.
  file(GLOB _e2e_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/e2e/*_test.cc)
  foreach(_t ${_e2e_tests})
    get_filename_component(_name ${_t} NAME_WE)
    target_compile_definitions(e2e_${_name} PRIVATE
      LANERCNN_SERVER_BIN="$<TARGET_FILE:lanercnn-server>"
      LANERCNN_CLIENT_BIN="$<TARGET_FILE:lanercnn-client>"
      LANERCNN_MAP_BIN="$<TARGET_FILE:lanercnn-map>")
    add_dependencies(e2e_${_name} lanercnn-server lanercnn-client lanercnn-map)
  endforeach()
endif()
