cmake_minimum_required(VERSION 3.25)
project(Inbetween VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# libinbetween.so (capi/) links the static libraries: they must be position-independent code.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

# Asserts check contracts (broken invariants are bugs): keep them on in every build but Release.
string(REPLACE "-DNDEBUG" "" CMAKE_CXX_FLAGS_RELWITHDEBINFO "${CMAKE_CXX_FLAGS_RELWITHDEBINFO}")

# ccache (Debian) makes rebuilds of a clean checkout cheap; used when present.
find_program(INBETWEEN_CCACHE ccache)
if(INBETWEEN_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${INBETWEEN_CCACHE})
endif()

option(INBETWEEN_WERROR "Treat warnings as errors (CI)" OFF)
set(INBETWEEN_SANITIZE "" CACHE STRING
    "Comma-separated sanitizers for every target, e.g. address,undefined or thread")
option(INBETWEEN_BUILD_TESTS "Build the test suite" ON)
option(INBETWEEN_BUILD_BENCH "Build the benchmarks" ON)
option(INBETWEEN_FUZZ "Build the libFuzzer targets in fuzz/ (clang only; see scripts/fuzz)" OFF)

# Every system dependency comes from a Debian 12 package (scripts/setup installs them).
find_package(glm REQUIRED)
find_package(FlatBuffers REQUIRED)
find_package(spdlog REQUIRED)
find_package(fmt REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)
find_path(ASIO_INCLUDE_DIR asio.hpp REQUIRED)
find_program(FLATC flatc REQUIRED)

# Asio is header-only; one imported target keeps its settings in one place.
add_library(inbetween_asio INTERFACE)
target_include_directories(inbetween_asio SYSTEM INTERFACE ${ASIO_INCLUDE_DIR})
target_compile_definitions(inbetween_asio INTERFACE ASIO_STANDALONE ASIO_NO_DEPRECATED)
target_link_libraries(inbetween_asio INTERFACE Threads::Threads)
add_library(inbetween::asio ALIAS inbetween_asio)

# cnats (Debian's libnats-dev), for the NATS cluster: the server's node and clients/nats.
# Debian's cnats-config.cmake names a static library the package does not ship, so
# find_package(cnats) fails; the shared library and its header are found directly, once.
find_library(INBETWEEN_CNATS_LIBRARY NAMES nats REQUIRED)
find_path(INBETWEEN_CNATS_INCLUDE_DIR nats/nats.h REQUIRED)
add_library(inbetween_cnats INTERFACE)
target_include_directories(inbetween_cnats SYSTEM INTERFACE ${INBETWEEN_CNATS_INCLUDE_DIR})
target_link_libraries(inbetween_cnats INTERFACE ${INBETWEEN_CNATS_LIBRARY})
add_library(inbetween::cnats ALIAS inbetween_cnats)

# Warnings go on our targets only, never on system headers.
function(inbetween_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
                                           -Wno-sign-conversion)
  if(INBETWEEN_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  if(INBETWEEN_SANITIZE AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    # GCC 12 with -fsanitize=address reports -Wmismatched-new-delete on the frames of Asio
    # coroutine frames (a known false positive, GCC PR middle-end/109224); keep it a warning there.
    # Instrumented code also makes GCC 12 report -Wmaybe-uninitialized inside libstdc++
    # (std::function in <regex>); that warning stays on, but not as an error, in these builds.
    target_compile_options(${target} PRIVATE -Wno-error=mismatched-new-delete
                                             -Wno-error=maybe-uninitialized)
  endif()
  if(INBETWEEN_SANITIZE MATCHES "thread" AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    # Asio's handler blocks issue std::atomic_thread_fence, which ThreadSanitizer does not model
    # (GCC's -Wtsan says so). What orders Asio's cross-thread work, its mutexes and atomics, TSan
    # does see; the warning is not a finding in our code.
    target_compile_options(${target} PRIVATE -Wno-tsan)
  endif()
endfunction()

if(INBETWEEN_SANITIZE)
  add_compile_options(-fsanitize=${INBETWEEN_SANITIZE} -fno-omit-frame-pointer
                      -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${INBETWEEN_SANITIZE})
endif()
# libFuzzer needs coverage instrumentation in every library it reaches, not just the fuzz targets.
# Highway compiles the batch kernels once per SIMD target, which with this instrumentation takes
# most of the build: the fuzz build keeps AVX2 (what x86 servers run) and the portable fallback.
if(INBETWEEN_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link)
  add_compile_definitions("HWY_DISABLED_TARGETS=(HWY_SSSE3|HWY_SSE4|HWY_AVX3|HWY_AVX3_DL)")
endif()

# Where the read-only shared test data lives when it is there: INBETWEEN_SHARED_DIR/data, by
# default ../shared beside the repository. Tests skip without it; $INBETWEEN_DATA_DIR, read when
# they run, points them at another data folder (tests/support/shared_data.h).
get_filename_component(inbetween_default_shared_dir "${CMAKE_SOURCE_DIR}/../shared" ABSOLUTE)
set(INBETWEEN_SHARED_DIR "${inbetween_default_shared_dir}" CACHE PATH
    "Folder whose data/ subfolder holds the shared test models (tests skip without it)")

add_subdirectory(runtime)
add_subdirectory(schema)
add_subdirectory(server)
add_subdirectory(clients)
add_subdirectory(tools)
add_subdirectory(capi)
include(cmake/install.cmake)
if(INBETWEEN_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
  add_subdirectory(tests)
endif()
if(INBETWEEN_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
if(INBETWEEN_FUZZ)
  add_subdirectory(fuzz)
endif()
