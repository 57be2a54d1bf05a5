# inbetween::c — libinbetween.so, the C API (include/inbetween/inbetween.h) over the runtime, the
# batch evaluator, the glTF importer and the C++ client. Only the inbetween_* functions are
# exported: the static libraries inside it (built position-independent for this) stay hidden, so
# an engine that links its own copy of GLM, FlatBuffers or Asio never meets ours.
add_library(inbetween_c SHARED
  src/common.cpp
  src/local.cpp
  src/remote.cpp
)
add_library(inbetween::c ALIAS inbetween_c)
target_include_directories(inbetween_c PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)
target_link_libraries(inbetween_c PRIVATE inbetween::runtime inbetween::batch inbetween::gltf
                                          inbetween::client)
target_compile_definitions(inbetween_c PRIVATE INBETWEEN_C_BUILDING
                                               INBETWEEN_C_VERSION="${PROJECT_VERSION}")
set(inbetween_c_exports ${CMAKE_CURRENT_SOURCE_DIR}/src/exports.map)
target_link_options(inbetween_c PRIVATE -Wl,--version-script=${inbetween_c_exports}
                                        -Wl,--exclude-libs,ALL -Wl,--no-undefined)
set_target_properties(inbetween_c PROPERTIES
  OUTPUT_NAME inbetween
  EXPORT_NAME c
  CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON
  VERSION ${PROJECT_VERSION}
  SOVERSION 1
  LINK_DEPENDS ${inbetween_c_exports})
inbetween_warnings(inbetween_c)
