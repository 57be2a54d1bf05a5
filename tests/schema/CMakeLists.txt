# Schema tests: the wire helpers, and compatibility between the live schema and the frozen 1.0
# copy in v1_0/. The copy is kept verbatim (so `flatc --conform` can compare the two); to link
# both into one test, its generated C++ is put in namespace inbetween::protocol_v1_0.
set(old_schema ${CMAKE_CURRENT_SOURCE_DIR}/v1_0/inbetween.fbs)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${old_schema})
file(READ ${old_schema} old_schema_text)
string(REPLACE "namespace inbetween.protocol;" "namespace inbetween.protocol_v1_0;"
       old_schema_text "${old_schema_text}")
set(renamed_schema ${CMAKE_CURRENT_BINARY_DIR}/v1_0_renamed/inbetween.fbs)
if(EXISTS ${renamed_schema})
  file(READ ${renamed_schema} previous_text)
else()
  set(previous_text "")
endif()
if(NOT previous_text STREQUAL old_schema_text)
  file(WRITE ${renamed_schema} "${old_schema_text}")
endif()

# inbetween::schema_v1_0: the generated 1.0 code, for tests that play an old client.
set(old_gen_dir ${CMAKE_CURRENT_BINARY_DIR}/generated)
inbetween_flatc(old_header SCHEMA ${renamed_schema}
                OUT_DIR ${old_gen_dir}/inbetween/protocol_v1_0 LANGUAGE cpp FLAGS --scoped-enums)
add_library(inbetween_schema_v1_0 INTERFACE ${old_header})
add_library(inbetween::schema_v1_0 ALIAS inbetween_schema_v1_0)
target_include_directories(inbetween_schema_v1_0 SYSTEM INTERFACE ${old_gen_dir})
target_link_libraries(inbetween_schema_v1_0 INTERFACE flatbuffers::flatbuffers)
target_compile_definitions(inbetween_schema_v1_0 INTERFACE FLATBUFFERS_USE_STD_SPAN)

inbetween_add_test(schema_tests
  SOURCES wire_test.cpp compat_test.cpp host_port_test.cpp pose_codec_test.cpp compact_codec_test.cpp
  LIBS inbetween::schema inbetween::schema_v1_0 inbetween::demo)

# The live schema must be a valid evolution of every frozen copy (fields only added).
add_test(NAME schema_conforms_to_v1_0
         COMMAND ${FLATC} --conform ${old_schema} ${INBETWEEN_SCHEMA_FILE})
