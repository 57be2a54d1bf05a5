file(GLOB record_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
inbetween_add_test(record_tests SOURCES ${record_test_sources}
                   LIBS inbetween::record inbetween::server inbetween::demo)
add_dependencies(record_tests inbetween)
