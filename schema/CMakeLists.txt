# inbetween::schema — the wire protocol. flatc generates the C++ code from inbetween.fbs into the
# build directory at build time (nothing generated is committed); src/wire.cpp adds the framing,
# verification and conversions every peer shares.

# inbetween_flatc(OUTPUT_VAR SCHEMA FILE OUT_DIR DIR LANGUAGE cpp|python [FLAGS …]): runs flatc on
# FILE at build time into DIR and sets OUTPUT_VAR to the generated file (a stamp for languages
# that write many files). Global, so tests and other clients can generate from the same schema.
function(inbetween_flatc output_var)
  cmake_parse_arguments(ARG "" "SCHEMA;OUT_DIR;LANGUAGE" "FLAGS" ${ARGN})
  get_filename_component(stem ${ARG_SCHEMA} NAME_WE)
  if(ARG_LANGUAGE STREQUAL "cpp")
    set(output ${ARG_OUT_DIR}/${stem}_generated.h)
    set(stamp_command "")
  else()
    set(output ${ARG_OUT_DIR}/${stem}.${ARG_LANGUAGE}.stamp)
    set(stamp_command COMMAND ${CMAKE_COMMAND} -E touch ${output})
  endif()
  add_custom_command(
    OUTPUT ${output}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${ARG_OUT_DIR}
    COMMAND ${FLATC} --${ARG_LANGUAGE} ${ARG_FLAGS} -o ${ARG_OUT_DIR} ${ARG_SCHEMA}
    ${stamp_command}
    DEPENDS ${ARG_SCHEMA} ${FLATC}
    COMMENT "flatc --${ARG_LANGUAGE} ${ARG_SCHEMA}"
    VERBATIM)
  set(${output_var} ${output} PARENT_SCOPE)
endfunction()

set(INBETWEEN_SCHEMA_FILE ${CMAKE_CURRENT_SOURCE_DIR}/inbetween.fbs CACHE INTERNAL
    "The protocol schema")
set(schema_gen_dir ${CMAKE_CURRENT_BINARY_DIR}/generated)
inbetween_flatc(schema_header SCHEMA ${INBETWEEN_SCHEMA_FILE}
                OUT_DIR ${schema_gen_dir}/inbetween/protocol LANGUAGE cpp FLAGS --scoped-enums)

add_library(inbetween_schema src/wire.cpp src/websocket_message.cpp src/host_port.cpp src/pose_codec.cpp
            src/compact_codec.cpp ${schema_header})
# Decoders in every language must round exactly as the documented double-precision formulas do:
# no fused multiply-add in the codec.
set_source_files_properties(src/compact_codec.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
add_library(inbetween::schema ALIAS inbetween_schema)
target_include_directories(inbetween_schema PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
# Generated code is not ours to warn about: include it as a system directory.
# Installed beside the schema headers (cmake/install.cmake).
target_include_directories(inbetween_schema SYSTEM PUBLIC $<BUILD_INTERFACE:${schema_gen_dir}>)
target_link_libraries(inbetween_schema PUBLIC flatbuffers::flatbuffers inbetween::runtime)
# FlatBuffers uses std::span only when <span> happened to be included before its headers, else a
# span of its own: FlatBufferBuilder::GetBufferSpan() would then return different types in
# different translation units (an ODR violation). Fix the choice for every user.
target_compile_definitions(inbetween_schema PUBLIC FLATBUFFERS_USE_STD_SPAN)
inbetween_warnings(inbetween_schema)
