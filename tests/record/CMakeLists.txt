set(record_test_sources
  record_replay_test.cpp
)
inbetween_add_test(record_tests SOURCES ${record_test_sources}
                   LIBS inbetween::record inbetween::server inbetween::demo inbetween::schema
                        nlohmann_json::nlohmann_json)
add_dependencies(record_tests inbetween)
