# The C++ client library (against scripted fake servers and the real server in-process) and the
# real `inbetween` executable: `serve` as a child process, `client list|watch` against it.
inbetween_add_test(clients_tests
  SOURCES client_test.cpp cli_test.cpp
  LIBS inbetween::client inbetween::server inbetween::demo inbetween::gltf inbetween::record
       nlohmann_json::nlohmann_json spdlog::spdlog)
target_compile_definitions(clients_tests PRIVATE INBETWEEN_TOOL="$<TARGET_FILE:inbetween>")
add_dependencies(clients_tests inbetween)

# The Compact stream the C++ client's decoder checks and writes, for the cross-check with the
# Python client's decoder (tests/python/test_compact.py, which requires this fixture).
add_executable(compact_stream_fixture compact_stream_fixture.cpp)
target_link_libraries(compact_stream_fixture PRIVATE
  inbetween::client inbetween::demo nlohmann_json::nlohmann_json)
inbetween_warnings(compact_stream_fixture)
set(INBETWEEN_COMPACT_STREAM_DIR ${CMAKE_CURRENT_BINARY_DIR}/compact_stream CACHE INTERNAL
    "Where compact_stream_fixture writes the cross-check stream")
add_test(NAME compact_stream_fixture
         COMMAND compact_stream_fixture ${INBETWEEN_COMPACT_STREAM_DIR})
set_tests_properties(compact_stream_fixture PROPERTIES FIXTURES_SETUP compact_stream TIMEOUT 60)
