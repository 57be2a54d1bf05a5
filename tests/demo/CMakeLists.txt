# The demo rig, glTF export, and the export → import round trip. tinygltf is linked directly so the
# export tests can read the written files with tinygltf's own loader, independently of ours.
set(demo_test_sources
  demo_rig_test.cpp
  demo_mesh_test.cpp
  demo_mesh_export_test.cpp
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

# Khronos' glTF-Validator (npm package gltf-validator, pinned in validator/package.json and
# installed there by scripts/setup) on the demo library with its body: no error, no warning.
# Skipped, saying why, without node or the package.
add_executable(write_demo_library write_demo_library.cpp)
target_link_libraries(write_demo_library PRIVATE inbetween::demo inbetween::gltf)
inbetween_warnings(write_demo_library)
find_program(INBETWEEN_NODE node)
add_test(NAME demo_glb_validator
         COMMAND ${CMAKE_COMMAND} -DWRITER=$<TARGET_FILE:write_demo_library>
                 -DNODE=${INBETWEEN_NODE} -DOUT_DIR=${CMAKE_CURRENT_BINARY_DIR}/validated
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/validator/run_validator.cmake)
set_tests_properties(demo_glb_validator PROPERTIES SKIP_REGULAR_EXPRESSION "SKIPPED:" TIMEOUT 120)
