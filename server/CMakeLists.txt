# inbetween::server — the pose server library (the `inbetween serve` command is in tools/).
add_library(inbetween_server
  src/clip_library.cpp
  src/connection.cpp
  src/outbox.cpp
  src/server.cpp
  src/tick_evaluator.cpp
  src/tick_stats.cpp
)
add_library(inbetween::server ALIAS inbetween_server)
target_include_directories(inbetween_server PUBLIC include)
# spdlog is public: ServerConfig takes the logger to write to.
target_link_libraries(inbetween_server
  PUBLIC inbetween::runtime inbetween::schema spdlog::spdlog
  PRIVATE inbetween::asio)
target_compile_definitions(inbetween_server PRIVATE
  INBETWEEN_SERVER_VERSION="${PROJECT_VERSION}")
# The modules the server builds on, while they land one by one.
foreach(module batch demo gltf)
  string(TOUPPER ${module} upper)
  if(TARGET inbetween_${module})
    target_link_libraries(inbetween_server PRIVATE inbetween::${module})
    target_compile_definitions(inbetween_server PRIVATE INBETWEEN_SERVER_HAVE_${upper}=1)
  endif()
endforeach()
inbetween_warnings(inbetween_server)
