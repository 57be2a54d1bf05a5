# The NATS client library and `client list|watch --nats` against a real nats-server on loopback
# and a scripted owner (skipped without nats-server).
inbetween_add_test(nats_clients_tests
  SOURCES nats_client_test.cpp nats_cluster_test.cpp
  LIBS inbetween::nats_client inbetween::cnats nlohmann_json::nlohmann_json)
target_compile_definitions(nats_clients_tests PRIVATE INBETWEEN_TOOL="$<TARGET_FILE:inbetween>")
add_dependencies(nats_clients_tests inbetween)
