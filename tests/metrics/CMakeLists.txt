# /metrics, /healthz and /readyz: render_metrics and readiness on hand-set snapshots, the
# endpoints of a real server in-process, and Debian's prometheus scraping a real `inbetween
# serve` (skipped, saying why, where prometheus is not installed).
inbetween_add_test(metrics_tests
  SOURCES metrics_test.cpp metrics_server_test.cpp
  LIBS inbetween::server inbetween::client inbetween::demo inbetween::gltf spdlog::spdlog)

find_program(SYSTEM_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(SYSTEM_PYTHON3)
  add_test(NAME prometheus_scrape
           COMMAND ${SYSTEM_PYTHON3} -m unittest -v test_prometheus
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(prometheus_scrape PROPERTIES
    TIMEOUT 120
    SKIP_REGULAR_EXPRESSION "skipped 'prometheus is not installed"
    ENVIRONMENT "INBETWEEN_BIN=$<TARGET_FILE:inbetween>;PYTHONDONTWRITEBYTECODE=1")
endif()
