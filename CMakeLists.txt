cmake_minimum_required(VERSION 3.25)
project(lanercnn VERSION 0.1.0 LANGUAGES CXX)

# ---- Options -----------------------------------------------------------------
option(LANERCNN_BUILD_TRAINER "Build the libtorch trainer (train/)" OFF)
option(LANERCNN_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(LANERCNN_BUILD_TESTS "Build the GoogleTest suites" ON)
option(LANERCNN_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
set(LANERCNN_ISA "native" CACHE STRING
    "Instruction-set level: 'native' for local builds, or a portable -march value such as x86-64-v2 / x86-64-v3 for images")

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

include(cmake/LanercnnOptions.cmake)

# ---- Dependencies (Debian 12 packages; scripts/install-deps.sh installs them) --
find_package(Threads REQUIRED)
find_package(absl CONFIG REQUIRED)
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(Eigen3 3.4 CONFIG REQUIRED)
find_package(Boost 1.74 REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)
find_package(pugixml CONFIG REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(spdlog CONFIG REQUIRED)
find_package(PROJ CONFIG REQUIRED)
find_package(ZLIB REQUIRED)
find_package(OpenSSL REQUIRED)

# ---- Modules (dependencies point down DESIGN.md's table) ------------------------
add_subdirectory(proto)
add_subdirectory(mapdb)
add_subdirectory(scenes)
add_subdirectory(model)
add_subdirectory(eval)

if(LANERCNN_BUILD_TESTS)
  enable_testing()
  find_package(GTest CONFIG REQUIRED)
  include(GoogleTest)
  add_subdirectory(tests)
endif()
if(LANERCNN_BUILD_BENCHMARKS)
  find_package(benchmark CONFIG REQUIRED)
  add_subdirectory(bench)
endif()
