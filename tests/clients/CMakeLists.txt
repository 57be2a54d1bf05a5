# The C++ client library (against scripted fake servers and the real server in-process) and the
# real `inbetween` executable: `serve` as a child process, `client list|watch` against it.
inbetween_add_test(clients_tests
  SOURCES client_test.cpp cli_test.cpp
  LIBS inbetween::client inbetween::server inbetween::demo inbetween::gltf inbetween::record
       nlohmann_json::nlohmann_json spdlog::spdlog)
target_compile_definitions(clients_tests PRIVATE INBETWEEN_TOOL="$<TARGET_FILE:inbetween>")
add_dependencies(clients_tests inbetween)
