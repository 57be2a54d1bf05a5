file(GLOB runtime_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
inbetween_add_test(runtime_tests SOURCES ${runtime_test_sources} LIBS inbetween::runtime)
