# The demo rig, glTF export, and the export → import round trip. tinygltf is linked directly so the
# export tests can read the written files with tinygltf's own loader, independently of ours.
set(demo_test_sources
  demo_rig_test.cpp
  gltf_export_test.cpp
  gltf_roundtrip_test.cpp
)
inbetween_add_test(demo_tests SOURCES ${demo_test_sources}
                   LIBS inbetween::demo inbetween::gltf TinyGLTF::TinyGLTF)

# `inbetween demo` (and the `scripts/run` pipeline into `inbetween sample`) run as real processes.
# A test executable of its own, so that the library tests above never wait on the whole tool.
inbetween_add_test(demo_command_tests SOURCES demo_command_test.cpp
                   LIBS inbetween::demo nlohmann_json::nlohmann_json)
target_compile_definitions(demo_command_tests PRIVATE
  INBETWEEN_TOOL="$<TARGET_FILE:inbetween>"
  INBETWEEN_HAS_SAMPLE_COMMAND=1)
add_dependencies(demo_command_tests inbetween)
