# Server tests: the pure parts (playback clock, outbox, tick statistics, clip library) and
# integration tests that start the real server in-process on an ephemeral loopback port and talk
# to it over real sockets, including as a client built on the frozen 1.0 schema.
set(server_test_sources
  buffer_pool_test.cpp
  clip_library_test.cpp
  compact_delta_test.cpp
  counting_allocator.cpp
  compact_test.cpp
  composition_reload_test.cpp
  composition_test.cpp
  connection_host_test.cpp
  errors_test.cpp
  frame_extras_test.cpp
  hostile_peers_test.cpp
  old_client_test.cpp
  outbox_test.cpp
  playback_test.cpp
  reload_test.cpp
  server_test.cpp
  shared_frame_test.cpp
  slow_client_test.cpp
  websocket_test.cpp
  tick_scheduler_test.cpp
  tick_stats_test.cpp
)
inbetween_add_test(server_tests
  SOURCES ${server_test_sources}
  LIBS inbetween::server inbetween::client inbetween::schema_v1_0 inbetween::demo inbetween::gltf
       inbetween::blend spdlog::spdlog)
# White-box tests of the server's internals (outbox, buffer pool, playback, tick stats).
target_include_directories(server_tests PRIVATE ${CMAKE_SOURCE_DIR}/server/src)

# (1.5) The NATS cluster node: in-process against a real nats-server (nats_test.cpp) and three
# `inbetween serve --nats` processes on a three-node NATS cluster, killed and drained
# (nats_cluster_test.cpp). Skipped, saying why, where nats-server is not installed.
inbetween_add_test(nats_tests
  SOURCES nats_test.cpp nats_cluster_test.cpp
  LIBS inbetween::server inbetween::client inbetween::demo inbetween::gltf spdlog::spdlog
       inbetween::cnats)
target_compile_definitions(nats_tests PRIVATE INBETWEEN_BIN="$<TARGET_FILE:inbetween>")
add_dependencies(nats_tests inbetween)
