# The C API: libinbetween.so linked as an engine links it, against the reference evaluator and a
# real in-process server on loopback.
inbetween_add_test(capi_tests
  SOURCES capi_test.cpp
  LIBS inbetween::c inbetween::demo inbetween::gltf inbetween::server)
target_compile_definitions(capi_tests PRIVATE INBETWEEN_PROJECT_VERSION="${PROJECT_VERSION}")
