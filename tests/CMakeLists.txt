# Every tests/<module>/*_test.cc is compiled into one GoogleTest executable per
# module, tests/<module>_tests, and each test is registered with ctest on its
# own (labelled with the module), so ctest runs each in a fresh process. One
# executable per module, not per file: linking and discovering 70-odd sanitizer
# binaries cost more than compiling half of them. Tests find their fixtures
# through LANERCNN_SOURCE_DIR and the real data through $LANERCNN_DATA (default
# ../shared/data beside the checkout).
set(LANERCNN_DEFAULT_DATA "${CMAKE_SOURCE_DIR}/../shared/data")

# The helpers every suite shares (fixture and data paths, temp dirs), built once.
add_library(lanercnn_test_support STATIC ${CMAKE_CURRENT_SOURCE_DIR}/test_support.cc)
target_include_directories(lanercnn_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(lanercnn_test_support PUBLIC GTest::gtest lanercnn_options)
target_compile_definitions(lanercnn_test_support PRIVATE
  LANERCNN_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  LANERCNN_DEFAULT_DATA="${LANERCNN_DEFAULT_DATA}")

# lanercnn_add_test_executable(TARGET SOURCES... [DEPS ...] [LABEL module])
function(lanercnn_add_test_executable target)
  cmake_parse_arguments(ARG "" "LABEL" "SOURCES;DEPS" ${ARGN})
  add_executable(${target} ${ARG_SOURCES})
  target_link_libraries(${target} PRIVATE ${ARG_DEPS} lanercnn_test_support GTest::gtest
                        GTest::gmock GTest::gtest_main)
  target_compile_definitions(${target} PRIVATE
    LANERCNN_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    LANERCNN_DEFAULT_DATA="${LANERCNN_DEFAULT_DATA}"
    LANERCNN_MAP_CLI="$<TARGET_FILE:lanercnn-map>")
  add_dependencies(${target} lanercnn-map)
  gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60
    PROPERTIES LABELS ${ARG_LABEL} ENVIRONMENT "ASAN_OPTIONS=detect_leaks=1")
endfunction()

# A module's own tests may read its internal headers (<module>/src), as its
# tools do; INTERNALS names further modules whose internals a suite reads
# (train_torch: train's, e2e: the server's).
function(lanercnn_add_tests module)
  cmake_parse_arguments(ARG "" "" "DEPS;INTERNALS" ${ARGN})
  file(GLOB _tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/*_test.cc)
  lanercnn_add_test_executable(${module}_tests SOURCES ${_tests} DEPS ${ARG_DEPS} LABEL ${module})
  foreach(_internal ${module} ${ARG_INTERNALS})
    if(IS_DIRECTORY ${PROJECT_SOURCE_DIR}/${_internal}/src)
      target_include_directories(${module}_tests PRIVATE ${PROJECT_SOURCE_DIR}/${_internal}/src)
    endif()
  endforeach()
endfunction()

lanercnn_add_tests(base DEPS lanercnn_base nlohmann_json::nlohmann_json)
lanercnn_add_tests(input DEPS lanercnn_input)
lanercnn_add_tests(geo DEPS lanercnn_geo GeographicLib::GeographicLib)
lanercnn_add_tests(mapdb DEPS lanercnn_mapdb nlohmann_json::nlohmann_json)
# Projector tests check against GeographicLib's own forward/reverse.
target_link_libraries(mapdb_tests PRIVATE lanercnn_geo GeographicLib::GeographicLib)
foreach(_module scenes model eval)
  if(TARGET lanercnn_${_module})
    lanercnn_add_tests(${_module} DEPS lanercnn_${_module} nlohmann_json::nlohmann_json)
  endif()
endforeach()
lanercnn_add_tests(train DEPS lanercnn_train_core nlohmann_json::nlohmann_json)
if(TARGET lanercnn_train)
  # The libtorch trainer and its parity with the engine (-DLANERCNN_BUILD_TRAINER=ON).
  lanercnn_add_tests(train_torch DEPS lanercnn_train nlohmann_json::nlohmann_json INTERNALS train)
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
  lanercnn_add_tests(e2e DEPS lanercnn_server lanercnn_client lanercnn_eval nlohmann_json::nlohmann_json
                     INTERNALS server client)
  # The end-to-end tests also run the real binaries.
  target_compile_definitions(e2e_tests PRIVATE
    LANERCNN_SERVER_BIN="$<TARGET_FILE:lanercnn-server>"
    LANERCNN_CLIENT_BIN="$<TARGET_FILE:lanercnn-client>"
    LANERCNN_MAP_BIN="$<TARGET_FILE:lanercnn-map>")
  add_dependencies(e2e_tests lanercnn-server lanercnn-client lanercnn-map)
endif()

if(LANERCNN_TSAN)
  # The ThreadSanitizer pass checks the engine's concurrent calls without
  # building every model suite: engine_test alone (scripts/test.sh --tsan).
  lanercnn_add_test_executable(model_engine_tsan_tests
    SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/model/engine_test.cc
    DEPS lanercnn_model nlohmann_json::nlohmann_json LABEL model_tsan)
endif()
