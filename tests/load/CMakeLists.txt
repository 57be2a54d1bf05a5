file(GLOB load_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
inbetween_add_test(load_tests SOURCES ${load_test_sources}
                   LIBS inbetween::load inbetween::server nlohmann_json::nlohmann_json)
