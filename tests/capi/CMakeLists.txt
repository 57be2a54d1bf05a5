# The C API: libinbetween.so linked as an engine links it, against the reference evaluator and a
# real in-process server on loopback.
inbetween_add_test(capi_tests
  SOURCES capi_test.cpp
  LIBS inbetween::c inbetween::demo inbetween::gltf inbetween::server)
target_compile_definitions(capi_tests PRIVATE INBETWEEN_PROJECT_VERSION="${PROJECT_VERSION}")

# The same library from Python's ctypes, checked against `inbetween sample`.
find_program(SYSTEM_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
add_test(NAME capi_ctypes
         COMMAND ${SYSTEM_PYTHON3} -m unittest -v test_ctypes
         WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
set_tests_properties(capi_ctypes PROPERTIES
  TIMEOUT 120
  SKIP_RETURN_CODE 77
  ENVIRONMENT "INBETWEEN_LIBRARY=$<TARGET_FILE:inbetween_c>;INBETWEEN_BIN=$<TARGET_FILE:inbetween>;INBETWEEN_SANITIZE=${INBETWEEN_SANITIZE};PYTHONDONTWRITEBYTECODE=1")
