# `cmake --install BUILD [--prefix P]`: the `inbetween` executable, the libraries with their public
# headers, the CMake package (find_package(Inbetween CONFIG REQUIRED) gives Inbetween::runtime,
# ::gltf, ::batch, ::schema, ::client and ::c), the pkg-config file of the C API, the schema and
# the Python client. Each library's include root is installed whole: the root holds public headers
# only (private ones live beside the sources), so what is installed is what a user may include.
# tests/install checks every installed header compiles on its own and builds a consumer.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(INBETWEEN_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/Inbetween)

# Exported names drop the project prefix: inbetween_batch is Inbetween::batch. inbetween_asio is
# exported only because the static client library names it among its link-only dependencies.
set(inbetween_exported inbetween_runtime inbetween_gltf inbetween_batch inbetween_schema
                       inbetween_client inbetween_asio inbetween_c)
foreach(target inbetween_runtime inbetween_gltf inbetween_batch inbetween_schema inbetween_client
               inbetween_asio)
  string(REPLACE "inbetween_" "" export_name ${target})
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${export_name})
endforeach()

install(TARGETS ${inbetween_exported} EXPORT InbetweenTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS inbetween RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# The include roots of the exported targets, and flatc's header for the schema's.
install(DIRECTORY
  ${PROJECT_SOURCE_DIR}/runtime/include/
  ${PROJECT_SOURCE_DIR}/runtime/src/gltf/include/
  ${PROJECT_SOURCE_DIR}/runtime/src/batch/include/
  ${PROJECT_SOURCE_DIR}/schema/include/
  ${PROJECT_SOURCE_DIR}/clients/cpp/include/
  ${PROJECT_SOURCE_DIR}/capi/include/
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES ${PROJECT_BINARY_DIR}/schema/generated/inbetween/protocol/inbetween_generated.h
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/inbetween/protocol)

install(EXPORT InbetweenTargets NAMESPACE Inbetween:: DESTINATION ${INBETWEEN_CMAKE_DIR})
configure_package_config_file(${CMAKE_CURRENT_LIST_DIR}/InbetweenConfig.cmake.in
  ${PROJECT_BINARY_DIR}/InbetweenConfig.cmake INSTALL_DESTINATION ${INBETWEEN_CMAKE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/InbetweenConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/InbetweenConfig.cmake
              ${PROJECT_BINARY_DIR}/InbetweenConfigVersion.cmake
        DESTINATION ${INBETWEEN_CMAKE_DIR})

# pkg-config for the C API: relocatable (paths from the .pc file's own place), so a prefix given
# only at install time works.
file(RELATIVE_PATH inbetween_pc_to_prefix
     ${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_LIBDIR}/pkgconfig ${CMAKE_INSTALL_PREFIX})
configure_file(${CMAKE_CURRENT_LIST_DIR}/inbetween.pc.in ${PROJECT_BINARY_DIR}/inbetween.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/inbetween.pc
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)

# The protocol and the Python client (run it with PYTHONPATH=P/share/inbetween/python).
install(FILES ${INBETWEEN_SCHEMA_FILE} DESTINATION ${CMAKE_INSTALL_DATADIR}/inbetween)
install(DIRECTORY ${PROJECT_BINARY_DIR}/python/
        DESTINATION ${CMAKE_INSTALL_DATADIR}/inbetween/python
        PATTERN "*.stamp" EXCLUDE PATTERN "__pycache__" EXCLUDE)
