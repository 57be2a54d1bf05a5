include(GoogleTest)

# inbetween_add_test(NAME SOURCES … LIBS …): one test executable per module, registered with ctest.
# Tests find the shared data through $INBETWEEN_DATA_DIR or INBETWEEN_SHARED_DIR/data
# (tests/support/shared_data.h) and skip with a message when it is absent; gtest_discover_tests
# gives each test the SKIP_REGULAR_EXPRESSION that makes ctest count a GTEST_SKIP as skipped.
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

# Whether the shared data is there, as a test of its own: without it ctest's summary lists
# shared_test_data as skipped next to the tests that skipped for it, and its output says where it
# looked and how to point the tests elsewhere.
add_test(NAME shared_test_data
         COMMAND ${CMAKE_COMMAND} -DSHARED_DIR=${INBETWEEN_SHARED_DIR}
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/shared_data.cmake)
set_tests_properties(shared_test_data PROPERTIES
  SKIP_REGULAR_EXPRESSION "shared test data not found" TIMEOUT 30)

# INBETWEEN_DATA_DIR is read when the tests run: pointed at a folder without the data, a test that
# needs it is skipped, not run on the data configured in (checked on one such test).
add_test(NAME shared_data_dir_is_read_when_tests_run
         COMMAND gltf_tests --gtest_filter=GltfModels.SkinnedCharacters)
set_tests_properties(shared_data_dir_is_read_when_tests_run PROPERTIES
  ENVIRONMENT "INBETWEEN_DATA_DIR=${CMAKE_CURRENT_BINARY_DIR}/no-shared-data-here"
  PASS_REGULAR_EXPRESSION "\\[  SKIPPED \\] GltfModels.SkinnedCharacters" TIMEOUT 60)

# Every test folder, listed: a listed folder that is missing fails the configure step, so a
# rename cannot silently drop a suite. A new folder is added here.
add_subdirectory(runtime)
add_subdirectory(gltf)
add_subdirectory(bvh)
add_subdirectory(blend)
add_subdirectory(demo)
add_subdirectory(batch)
add_subdirectory(schema)
add_subdirectory(server)
add_subdirectory(clients)
add_subdirectory(nats_clients)
add_subdirectory(characters)
add_subdirectory(load)
add_subdirectory(record)
add_subdirectory(reconnect)
add_subdirectory(python)
add_subdirectory(websocket)
add_subdirectory(metrics)
add_subdirectory(web)
add_subdirectory(tools)
add_subdirectory(setup)
add_subdirectory(capi)
add_subdirectory(install)
