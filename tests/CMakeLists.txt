include(GoogleTest)

# inbetween_add_test(NAME SOURCES … LIBS …): one test executable per module, registered with ctest.
# Tests find ../shared/data through INBETWEEN_SHARED_DIR and skip with a message when it is absent.
function(inbetween_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
  target_compile_definitions(${name} PRIVATE
    INBETWEEN_SHARED_DIR="${INBETWEEN_SHARED_DIR}"
    INBETWEEN_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    INBETWEEN_BINARY_DIR="${CMAKE_BINARY_DIR}")
  inbetween_warnings(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endfunction()

# Every test folder, listed: a listed folder that is missing fails the configure step, so a
# rename cannot silently drop a suite. A new folder is added here.
add_subdirectory(runtime)
add_subdirectory(gltf)
add_subdirectory(bvh)
add_subdirectory(demo)
add_subdirectory(batch)
add_subdirectory(schema)
add_subdirectory(server)
add_subdirectory(clients)
add_subdirectory(characters)
add_subdirectory(load)
add_subdirectory(record)
add_subdirectory(reconnect)
add_subdirectory(python)
add_subdirectory(setup)
add_subdirectory(capi)
