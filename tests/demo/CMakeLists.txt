# The demo rig, glTF export, and the export → import round trip. tinygltf is linked directly so the
# export tests can read the written files with tinygltf's own loader, independently of ours.
file(GLOB demo_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
inbetween_add_test(demo_tests SOURCES ${demo_test_sources}
                   LIBS inbetween::demo inbetween::gltf TinyGLTF::TinyGLTF)
