# inbetween::nats_client — the C++ client of a pose-server cluster on NATS (schema/README.md,
# "A cluster on NATS"): clips, characters (create, describe, playback, remove), their frames, and
# the NATS load generator. On cnats (Debian libnats-dev: inbetween::cnats, the top-level CMake).
add_library(inbetween_nats_client
  src/nats_client.cpp
  src/nats_load.cpp
)
add_library(inbetween::nats_client ALIAS inbetween_nats_client)
target_include_directories(inbetween_nats_client PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(inbetween_nats_client
  PUBLIC inbetween::client inbetween::load
  PRIVATE inbetween::cnats)
inbetween_warnings(inbetween_nats_client)

# The failover measurement (bench/nats_failover.sh): a loopback cluster, kills and takeover times.
add_executable(nats_failover tools/nats_failover.cpp)
target_link_libraries(nats_failover PRIVATE inbetween::nats_client)
inbetween_warnings(nats_failover)
