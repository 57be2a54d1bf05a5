# The Python client's tests run the system interpreter (Debian's python3-flatbuffers lives in its
# dist-packages) against the real `inbetween serve`.
find_program(SYSTEM_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(SYSTEM_PYTHON3)
  add_test(NAME python_client
           COMMAND ${SYSTEM_PYTHON3} -m unittest -v test_client
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(python_client PROPERTIES
    TIMEOUT 120
    ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;INBETWEEN_BIN=$<TARGET_FILE:inbetween>;PYTHONDONTWRITEBYTECODE=1")
  # Compositions (protocol 1.4) against `inbetween sample --composition`.
  add_test(NAME python_composition
           COMMAND ${SYSTEM_PYTHON3} -m unittest -v test_composition
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(python_composition PROPERTIES
    TIMEOUT 120
    ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;INBETWEEN_BIN=$<TARGET_FILE:inbetween>;PYTHONDONTWRITEBYTECODE=1")
  # Root motion and events (protocol 1.5) against `inbetween sample --root-motion`.
  add_test(NAME python_frame_extras
           COMMAND ${SYSTEM_PYTHON3} -m unittest -v test_frame_extras
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(python_frame_extras PROPERTIES
    TIMEOUT 120
    ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;INBETWEEN_BIN=$<TARGET_FILE:inbetween>;PYTHONDONTWRITEBYTECODE=1")
  # The Compact cross-check: decodes the stream compact_stream_fixture (tests/clients) wrote and
  # checked with the C++ decoder, then `watch --encoding compact` of both clients against the
  # real server.
  add_test(NAME python_compact_cross_check
           COMMAND ${SYSTEM_PYTHON3} -m unittest -v test_compact
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(python_compact_cross_check PROPERTIES
    TIMEOUT 120 FIXTURES_REQUIRED compact_stream
    ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;INBETWEEN_COMPACT_STREAM_DIR=${INBETWEEN_COMPACT_STREAM_DIR};INBETWEEN_BIN=$<TARGET_FILE:inbetween>;PYTHONDONTWRITEBYTECODE=1")
else()
  message(WARNING "no /usr/bin/python3: the Python client tests are not run")
endif()
