# Compiler flags shared by every lanercnn target, applied through the
# `lanercnn_options` interface library so third-party code is not affected.
add_library(lanercnn_options INTERFACE)
target_compile_options(lanercnn_options INTERFACE -Wall -Wextra -Wpedantic)
# GCC 12 reports -Wmaybe-uninitialized inside its own avx512fintrin.h when
# Eigen's AVX-512 kernels are inlined (GCC bug 105593, _mm512_undefined_ps);
# the warning is noise there and cannot be silenced per header.
target_compile_options(lanercnn_options INTERFACE $<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>)
# The engine parallelises its own loops (row chunks under OpenMP, each chunk's
# GEMM on one thread): Eigen's internal GEMM threading would nest inside them,
# and on small products it costs more than it gains, badly so on a busy
# machine. One definition for every target keeps Eigen's templates identical
# across translation units.
target_compile_definitions(lanercnn_options INTERFACE EIGEN_DONT_PARALLELIZE)
# Line tables only: enough for stack traces, sanitizer reports and perf, and
# full debug info made every build about 30 % slower to compile (the project
# is built three times in CI). -DLANERCNN_FULL_DEBUG_INFO=ON keeps -g.
option(LANERCNN_FULL_DEBUG_INFO "Full debug info (-g) instead of line tables (-g1)" OFF)
if(NOT LANERCNN_FULL_DEBUG_INFO)
  target_compile_options(lanercnn_options INTERFACE $<$<CONFIG:RelWithDebInfo,Debug>:-g1>)
endif()
# Boost 1.74 geometry includes headers it deprecated itself; the notice is noise.
target_compile_definitions(lanercnn_options INTERFACE BOOST_ALLOW_DEPRECATED_HEADERS)
if(LANERCNN_ISA)
  target_compile_options(lanercnn_options INTERFACE -march=${LANERCNN_ISA})
endif()
if(LANERCNN_BUILD_FUZZERS)
  # Coverage instrumentation for libFuzzer in every library it reaches, and
  # the sanitizers that turn silent memory errors into findings.
  target_compile_options(lanercnn_options INTERFACE -fsanitize=fuzzer-no-link,address,undefined
                         -fno-omit-frame-pointer)
  target_link_options(lanercnn_options INTERFACE -fsanitize=address,undefined)
endif()
if(LANERCNN_TSAN)
  # ThreadSanitizer for the concurrency tests (scripts/test.sh --tsan).
  # Debian's protobuf, abseil and gRPC are not built with TSan, and some of
  # their headers change class layouts when __SANITIZE_THREAD__ is set
  # (protobuf's MapField grows by 8 bytes): undefining it keeps our code's
  # view of those classes the same as the libraries' while the compiler
  # still instruments every access in our code. -Wtsan only says that
  # atomic_thread_fence (in Boost.Asio) is not modelled.
  target_compile_options(lanercnn_options INTERFACE -fsanitize=thread -fno-omit-frame-pointer
                         -U__SANITIZE_THREAD__ $<$<CXX_COMPILER_ID:GNU>:-Wno-tsan>)
  target_link_options(lanercnn_options INTERFACE -fsanitize=thread)
endif()
if(LANERCNN_SANITIZE)
  target_compile_options(lanercnn_options INTERFACE
    -fsanitize=address,undefined,float-cast-overflow -fno-omit-frame-pointer
    -fno-sanitize-recover=undefined,float-cast-overflow)
  target_link_options(lanercnn_options INTERFACE -fsanitize=address,undefined,float-cast-overflow)
endif()

# lanercnn_add_library(NAME DIR [DEPS ...]): a module library whose sources are
# every DIR/src/*.cc and whose public headers live in DIR/include.
function(lanercnn_add_library name dir)
  cmake_parse_arguments(ARG "" "" "DEPS;PRIVATE_DEPS" ${ARGN})
  file(GLOB _srcs CONFIGURE_DEPENDS ${dir}/src/*.cc)
  if(NOT _srcs)
    return()  # A module whose sources are not written yet.
  endif()
  add_library(${name} STATIC ${_srcs})
  target_include_directories(${name} PRIVATE ${dir}/src)
  # A module that another module includes exports include/; the server and
  # other leaves have only internal headers.
  if(IS_DIRECTORY ${dir}/include)
    target_include_directories(${name} PUBLIC ${dir}/include)
  endif()
  target_link_libraries(${name} PUBLIC ${ARG_DEPS} lanercnn_options PRIVATE ${ARG_PRIVATE_DEPS})
endfunction()
