set(reconnect_test_sources
  reconnecting_client_test.cpp
)
inbetween_add_test(reconnect_tests SOURCES ${reconnect_test_sources}
                   LIBS inbetween::client inbetween::server)
