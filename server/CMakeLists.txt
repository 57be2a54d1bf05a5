# inbetween::server — the pose server library (the `inbetween serve` command is in tools/).
add_subdirectory(websocket)
add_library(inbetween_server
  src/buffer_pool.cpp
  src/clip_library.cpp
  src/compact_deltas.cpp
  src/connection.cpp
  src/http_session.cpp
  src/websocket_connection.cpp
  src/frame_encoder.cpp
  src/frame_extras.cpp
  src/metrics.cpp
  src/nats_node.cpp
  src/outbox.cpp
  src/served_composition.cpp
  src/server.cpp
  src/shared_frame.cpp
  src/tick_evaluator.cpp
  src/tick_scheduler.cpp
  src/tick_stats.cpp
)
add_library(inbetween::server ALIAS inbetween_server)
# The server's internals (outbox, buffer pool, playback clock, tick statistics) are private headers
# under src/; only the server tests reach them, as white-box tests.
target_include_directories(inbetween_server PUBLIC include PRIVATE src)
# spdlog is public: ServerConfig takes the logger to write to; inbetween::loader too: ClipLibrary
# takes its LoadOptions.
# inbetween::cnats for the NATS cluster node (src/nats_node.cpp).
target_link_libraries(inbetween_server
  PUBLIC inbetween::runtime inbetween::schema spdlog::spdlog inbetween::loader inbetween::websocket
  PRIVATE inbetween::asio inbetween::batch inbetween::blend inbetween::demo inbetween::gltf
          inbetween::cnats)
target_compile_definitions(inbetween_server PRIVATE
  INBETWEEN_SERVER_VERSION="${PROJECT_VERSION}")
inbetween_warnings(inbetween_server)
# GCC 12 flags Asio's coroutine frames (allocated by awaitable_frame_base::operator new, freed by
# its matching operator delete) as mismatched once inlining sees through them, notably under
# -fsanitize: a known false positive (see erigontech/silkworm#2046, chriskohlhoff/asio#1391).
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(inbetween_server PRIVATE -Wno-mismatched-new-delete)
endif()
