# inbetween::client — the C++ client library: MessageStream (framing with deadlines) and Client
# (handshake, list, subscribe, playback, frames with their skeleton).
add_library(inbetween_client
  src/client.cpp
  src/frame_decoder.cpp
  src/message_stream.cpp
  src/reconnecting_client.cpp
)
add_library(inbetween::client ALIAS inbetween_client)
target_include_directories(inbetween_client PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(inbetween_client
  PUBLIC inbetween::runtime inbetween::schema
  PRIVATE inbetween::asio)
inbetween_warnings(inbetween_client)
