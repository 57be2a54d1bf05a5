file(GLOB batch_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
inbetween_add_test(batch_tests SOURCES ${batch_test_sources} LIBS inbetween::batch)
