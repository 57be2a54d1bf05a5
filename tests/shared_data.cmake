# The ctest test shared_test_data: `cmake -DSHARED_DIR=DIR -P shared_data.cmake`. It looks where
# tests/support/shared_data.h looks ($INBETWEEN_DATA_DIR, else DIR/data) and says what it found;
# without the data its message matches the test's SKIP_REGULAR_EXPRESSION, so ctest's summary
# lists it as skipped beside every test that skipped for the same reason.
if(NOT "$ENV{INBETWEEN_DATA_DIR}" STREQUAL "")
  set(dir "$ENV{INBETWEEN_DATA_DIR}")
else()
  set(dir "${SHARED_DIR}/data")
endif()
if(IS_DIRECTORY "${dir}/gltf")
  message("shared test data found at ${dir}")
else()
  message(FATAL_ERROR "shared test data not found at ${dir} (no gltf/ folder): the tests that "
          "use the public models are skipped. Set INBETWEEN_DATA_DIR to the data folder, or "
          "configure with -DINBETWEEN_SHARED_DIR=DIR for DIR/data (README: Test data).")
endif()
