# The `inbetween` executable: main.cpp plus one *_command.cpp per subcommand (a new one is added
# here; each registers itself, see command_registry.h).
add_executable(inbetween
  main.cpp
  characters_command.cpp
  client_command.cpp
  demo_command.cpp
  load_command.cpp
  record_command.cpp
  sample_command.cpp
  serve_command.cpp
)
target_link_libraries(inbetween PRIVATE CLI11::CLI11 inbetween::runtime nlohmann_json::nlohmann_json)
# `sample` and `serve` load every animation format through inbetween::loader.
target_link_libraries(inbetween PRIVATE inbetween::loader inbetween::blend_json)
target_link_libraries(inbetween PRIVATE inbetween::gltf inbetween::demo inbetween::batch
                                        inbetween::server inbetween::client inbetween::load
                                        inbetween::characters inbetween::record
                                        inbetween::nats_client)
target_compile_definitions(inbetween PRIVATE INBETWEEN_VERSION="${PROJECT_VERSION}")
inbetween_warnings(inbetween)
