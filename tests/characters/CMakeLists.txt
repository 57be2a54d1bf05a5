set(characters_test_sources
  interpolation_buffer_test.cpp
  network_playout_test.cpp
  state_machine_test.cpp
)
inbetween_add_test(characters_tests SOURCES ${characters_test_sources}
                   LIBS inbetween::characters inbetween::server inbetween::demo inbetween::asio
                        inbetween::blend)
