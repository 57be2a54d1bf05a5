# The WebSocket framing on its own (frame reader and handshake against RFC 6455's examples), and
# the server's WebSocket and HTTP endpoint against Debian's python3-websockets client.
inbetween_add_test(websocket_tests
  SOURCES websocket_frame_test.cpp
  LIBS inbetween::websocket)

find_program(SYSTEM_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(SYSTEM_PYTHON3)
  add_test(NAME websocket_conformance
           COMMAND ${SYSTEM_PYTHON3} -m unittest -v test_websocket
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(websocket_conformance PROPERTIES
    TIMEOUT 120
    ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;INBETWEEN_BIN=$<TARGET_FILE:inbetween>;PYTHONDONTWRITEBYTECODE=1")
endif()
