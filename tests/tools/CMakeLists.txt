# The `inbetween` executable's command line as a new user meets it: --version, help, one exit
# status for every error, readable option errors, HOST:PORT spellings, start-up hints.
inbetween_add_test(tools_tests
  SOURCES command_line_test.cpp
  LIBS inbetween::schema)
target_compile_definitions(tools_tests PRIVATE INBETWEEN_TOOL="$<TARGET_FILE:inbetween>")
add_dependencies(tools_tests inbetween)
