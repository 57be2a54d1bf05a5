set(gltf_test_sources
  gltf_events_test.cpp
  gltf_hostile_test.cpp
  gltf_import_test.cpp
  gltf_models_test.cpp
  sample_command_test.cpp
  sample_root_motion_test.cpp
)
inbetween_add_test(gltf_tests SOURCES ${gltf_test_sources}
                   LIBS inbetween::gltf inbetween::loader nlohmann_json::nlohmann_json)
# sample_command_test.cpp runs the built `inbetween` executable.
add_dependencies(gltf_tests inbetween)
