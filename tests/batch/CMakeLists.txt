file(GLOB batch_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
inbetween_add_test(batch_tests SOURCES ${batch_test_sources} LIBS inbetween::batch)
# White-box tests of the module's private helpers (time_mapping_test.cpp) include its headers.
target_include_directories(batch_tests PRIVATE ${CMAKE_SOURCE_DIR}/runtime/src/batch)
