# The demo rig, glTF export, and the export → import round trip. tinygltf is linked directly so the
# export tests can read the written files with tinygltf's own loader, independently of ours.
file(GLOB demo_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
list(FILTER demo_test_sources EXCLUDE REGEX "demo_command_test\\.cpp$")
# The round trip needs the importer, which lands separately; without it the rest still builds.
if(NOT EXISTS ${CMAKE_SOURCE_DIR}/runtime/src/gltf/gltf_import.cpp)
  list(FILTER demo_test_sources EXCLUDE REGEX "gltf_roundtrip_test\\.cpp$")
endif()
inbetween_add_test(demo_tests SOURCES ${demo_test_sources}
                   LIBS inbetween::demo inbetween::gltf TinyGLTF::TinyGLTF)

# `inbetween demo` (and the `scripts/run` pipeline into `inbetween sample`) run as real processes.
# A test executable of its own, so that the library tests above never wait on the whole tool.
if(EXISTS ${CMAKE_SOURCE_DIR}/tools/sample_command.cpp)
  set(INBETWEEN_HAS_SAMPLE_COMMAND ON)
endif()
if(TARGET inbetween)
  inbetween_add_test(demo_command_tests SOURCES demo_command_test.cpp
                     LIBS inbetween::demo nlohmann_json::nlohmann_json)
  target_compile_definitions(demo_command_tests PRIVATE
    INBETWEEN_TOOL="$<TARGET_FILE:inbetween>"
    INBETWEEN_HAS_SAMPLE_COMMAND=$<BOOL:${INBETWEEN_HAS_SAMPLE_COMMAND}>)
  add_dependencies(demo_command_tests inbetween)
endif()
