# The installed prefix, as an engine programmer uses it (test_install.py says what is checked):
# cmake --install into a temporary prefix, tests/consumer built with find_package, examples/c
# built with pkg-config and compared against the installed `inbetween`. Needs the whole build
# (ctest runs after it); about a minute on two cores.
find_program(SYSTEM_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(INBETWEEN_SANITIZE)
  set(install_sanitize_flags "-fsanitize=${INBETWEEN_SANITIZE} -fno-omit-frame-pointer")
else()
  set(install_sanitize_flags "")
endif()
add_test(NAME install_prefix
         COMMAND ${SYSTEM_PYTHON3} -m unittest -v test_install
         WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
set_tests_properties(install_prefix PROPERTIES
  TIMEOUT 300
  ENVIRONMENT "INBETWEEN_BUILD_DIR=${CMAKE_BINARY_DIR};INBETWEEN_SOURCE_DIR=${CMAKE_SOURCE_DIR};INBETWEEN_SANITIZE_FLAGS=${install_sanitize_flags};PYTHONDONTWRITEBYTECODE=1")
