# scripts/setup and scripts/check-setup, run by the system interpreter: the check must name the
# package a setup list lacks (tested on lists and trees made for the purpose, against this build's
# own dependency records), and setup must say in one line what to install when it cannot.
find_program(SYSTEM_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(SYSTEM_PYTHON3)
  add_test(NAME setup_scripts
           COMMAND ${SYSTEM_PYTHON3} -m unittest -v test_setup
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(setup_scripts PROPERTIES
    TIMEOUT 300
    ENVIRONMENT "INBETWEEN_SOURCE_DIR=${CMAKE_SOURCE_DIR};INBETWEEN_BUILD_DIR=${CMAKE_BINARY_DIR};PYTHONDONTWRITEBYTECODE=1")
else()
  message(WARNING "no /usr/bin/python3: the setup scripts' tests are not run")
endif()
