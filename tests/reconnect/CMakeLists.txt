file(GLOB reconnect_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
inbetween_add_test(reconnect_tests SOURCES ${reconnect_test_sources}
                   LIBS inbetween::client inbetween::server)
