file(GLOB characters_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
inbetween_add_test(characters_tests SOURCES ${characters_test_sources}
                   LIBS inbetween::characters inbetween::server inbetween::demo inbetween::asio)
