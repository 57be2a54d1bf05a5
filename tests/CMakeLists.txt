include(GoogleTest)

# inbetween_add_test(NAME SOURCES … LIBS …): one test executable per module, registered with ctest.
# Tests find ../shared/data through INBETWEEN_SHARED_DIR and skip with a message when it is absent.
function(inbetween_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/..)
  target_compile_definitions(${name} PRIVATE
    INBETWEEN_SHARED_DIR="${INBETWEEN_SHARED_DIR}"
    INBETWEEN_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    INBETWEEN_BINARY_DIR="${CMAKE_BINARY_DIR}")
  inbetween_warnings(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endfunction()

foreach(module runtime gltf demo batch schema server clients characters load record reconnect python tools
               setup)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
