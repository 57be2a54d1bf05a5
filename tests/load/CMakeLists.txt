set(load_test_sources
  load_generator_test.cpp
)
inbetween_add_test(load_tests SOURCES ${load_test_sources}
                   LIBS inbetween::load inbetween::server inbetween::schema
                        nlohmann_json::nlohmann_json)
# LoadCommand tests run the `inbetween load` executable.
add_dependencies(load_tests inbetween)
