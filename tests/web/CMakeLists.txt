# The JavaScript client and the browser viewer (clients/web), run with Node's test runner:
#   web_format      number formats against the C++ tools' (format_reference, below)
#   web_decoding    the Compact decoder against the C++ one, bit for bit (compact_stream fixture)
#   web_cli         `node cli.mjs list|watch` against `inbetween client list|watch` on a server
#   web_viewer      the page in headless Chromium against the reference evaluator
# Without node and clients/web/node_modules (see clients/web/CMakeLists.txt) one test says so and
# counts as skipped.
add_executable(format_reference format_reference.cpp)
target_include_directories(format_reference PRIVATE ${CMAKE_SOURCE_DIR}/tools)
target_link_libraries(format_reference PRIVATE inbetween::runtime nlohmann_json::nlohmann_json)
inbetween_warnings(format_reference)

if(NOT INBETWEEN_WEB_ENABLED)
  add_test(NAME web_tests
           COMMAND ${CMAKE_COMMAND} -E echo
                   "web tests skipped: the inbetween_web target is not built (node or "
                   "clients/web/node_modules missing; scripts/setup installs both)")
  set_tests_properties(web_tests PROPERTIES SKIP_REGULAR_EXPRESSION "web tests skipped"
                                            TIMEOUT 30)
  return()
endif()

set(web_env
  "INBETWEEN_WEB_BUILD=${INBETWEEN_WEB_BUILD}"
  "INBETWEEN_BIN=$<TARGET_FILE:inbetween>"
  "INBETWEEN_SOURCE_DIR=${CMAKE_SOURCE_DIR}"
  "INBETWEEN_FORMAT_REFERENCE=$<TARGET_FILE:format_reference>"
  "INBETWEEN_COMPACT_STREAM_DIR=${INBETWEEN_COMPACT_STREAM_DIR}"
  "INBETWEEN_SHARED_DIR=${INBETWEEN_SHARED_DIR}")
# Node 20 has WebSocket behind a flag; its test runner prints TAP, which ctest shows on failure.
set(node_test ${INBETWEEN_NODE} --experimental-websocket --disable-warning=ExperimentalWarning
    --test --test-reporter=spec)

add_test(NAME web_format COMMAND ${node_test} test_format.mjs
         WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
set_tests_properties(web_format PROPERTIES TIMEOUT 60 ENVIRONMENT "${web_env}")

add_test(NAME web_decoding COMMAND ${node_test} test_decoding.mjs
         WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
set_tests_properties(web_decoding PROPERTIES TIMEOUT 60 ENVIRONMENT "${web_env}"
                                             FIXTURES_REQUIRED compact_stream)

add_test(NAME web_cli COMMAND ${node_test} test_cli.mjs
         WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
set_tests_properties(web_cli PROPERTIES TIMEOUT 120 ENVIRONMENT "${web_env}")

add_test(NAME web_viewer COMMAND ${node_test} test_viewer.mjs
         WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
set_tests_properties(web_viewer PROPERTIES TIMEOUT 120 ENVIRONMENT "${web_env}")
