file(GLOB gltf_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
inbetween_add_test(gltf_tests SOURCES ${gltf_test_sources}
                   LIBS inbetween::gltf nlohmann_json::nlohmann_json)
# sample_command_test.cpp runs the built `inbetween` executable.
add_dependencies(gltf_tests inbetween)
